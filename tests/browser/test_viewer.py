"""`cannula view`'s page in a real browser: Debian's Chromium, headless, WebGL on SwiftShader
(scripts/headless_view.py). The page must load with no console error and fetch nothing, draw
each tube in its colour where its backbone projects, move the robot with the time slider and
with play, and show one configuration without a trajectory. Skipped, saying what to install,
where Chromium, its driver or Selenium is missing."""
import json
import os
import subprocess
import sys
import time

import pytest

SOURCE = os.environ.get("CANNULA_SOURCE_DIR",
                        os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
sys.path.insert(0, os.path.join(SOURCE, "scripts"))
import headless_view  # noqa: E402

CLI = os.environ.get("CANNULA_CLI", os.path.join(SOURCE, "build", "cannula"))
SCENE = os.path.join(SOURCE, "environments", "airways", "tortuous_tube.yaml")

if headless_view.missing():
    pytest.skip("the browser tests need " + ", ".join(headless_view.missing()) + " (" +
                headless_view.INSTALL + ")", allow_module_level=True)


def cannula(*args):
    r = subprocess.run([CLI, *args, "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr + r.stdout
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def browser():
    driver = headless_view.launch(900, 700)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    d = tmp_path_factory.mktemp("view")
    traj = str(d / "traj.json")
    # Deterministic (a loaded machine cannot make it fail): from fully retracted to 12 mm out.
    planned = cannula("plan", "--scene", SCENE, "--target", "0,0,22", "--iterations", "5000",
                      "--out", traj)
    assert planned["status"] == "solved"
    trajectory = str(d / "trajectory.html")
    cannula("view", "--scene", SCENE, "--trajectory", traj, "--out", trajectory,
            "--spacing", "0.5")
    # One configuration with every tube well out of the one around it.
    one = str(d / "one.html")
    cannula("view", "--scene", SCENE, "--translation=-135,-200,-265", "--rotation", "0,60,-40",
            "--out", one, "--spacing", "0.5")
    # Far from the world origin: a box and an octree of 100 voxels in front of the robot, and
    # the same robot with no environment at all.
    with open(d / "voxels.xyz", "w") as f:
        for i in range(10):
            for j in range(10):
                f.write("%g %g 335.5\n" % (195.5 + i, 15.5 + j))
    robot = os.path.join(SOURCE, "environments", "robots", "three_tube.yaml")
    base = "length_unit: mm\nrobot: %s\nbase_pose: {position: [200, 20, 300]}\n" % robot
    box = "  - {type: box, size: [4, 4, 4], pose: {position: [215, 20, 335]}, role: obstacle}\n"
    octree = "  - {type: octree, file: voxels.xyz, resolution: 1, role: obstacle}\n"
    for name, entries in (("octree", octree), ("box", box), ("both", box + octree), ("bare", "")):
        with open(d / (name + ".yaml"), "w") as f:
            f.write(base + ("environment:\n" + entries if entries else ""))
    pages = {"trajectory": trajectory, "one": one}
    for name in ("octree", "box", "both", "bare"):
        pages[name] = str(d / (name + ".html"))
        cannula("view", "--scene", str(d / (name + ".yaml")), "--translation=-120,-160,-200",
                "--rotation", "0,0,0", "--out", pages[name])
    return pages


def closest_colour(pixel, colours):
    """Index of the colour of `colours` nearest to `pixel` in chromaticity (the direction of
    RGB: shading scales a colour, it does not turn it)."""
    def unit(c):
        n = sum(x * x for x in c[:3]) ** 0.5 or 1.0
        return [x / n for x in c[:3]]
    p = unit(pixel)
    return max(range(len(colours)), key=lambda i: sum(a * b for a, b in zip(p, unit(colours[i]))))


def tube_pixels(driver, tube):
    """How many of tube `tube`'s exposed backbone points show its colour, and how many were
    looked at (points outside the canvas skipped)."""
    w, h = driver.execute_script(
        "const c = document.querySelector('#view canvas'); return [c.clientWidth, c.clientHeight]")
    colours = driver.execute_script("return cannulaView.tubeColours") + [[255, 255, 255]]
    points = [p for p in driver.execute_script("return cannulaView.exposedBackbone(arguments[0])", tube)
              if 2 <= p[0] < w - 2 and 2 <= p[1] < h - 2]
    hits = 0
    for x, y in points:
        rgba = driver.execute_script("return cannulaView.pixel(arguments[0], arguments[1])", x, y)
        hits += closest_colour(rgba, colours) == tube
    return hits, len(points)


def test_the_page_loads_offline_with_no_console_error(browser, pages):
    for page in pages.values():
        log = headless_view.open_page(browser, page)
        assert [m for m in log if m["level"] in ("SEVERE", "WARNING")] == []
        # Everything is inlined: the page fetched nothing.
        assert browser.execute_script("return performance.getEntriesByType('resource').length") == 0
        assert browser.execute_script("return cannulaView.loadMs") > 0


def test_each_tube_is_drawn_in_its_colour_where_its_backbone_projects(browser, pages):
    headless_view.open_page(browser, pages["one"])
    browser.execute_script("cannulaView.setLayer('airway', false); cannulaView.setLayer('closest', false)")
    colours = browser.execute_script("return cannulaView.tubeColours")
    assert len(colours) == 3 and len({tuple(c) for c in colours}) == 3
    for tube in range(3):
        hits, looked = tube_pixels(browser, tube)
        assert looked >= 5, "tube %d: too few backbone points on the canvas" % tube
        assert hits >= 0.8 * looked, "tube %d: %d of %d pixels in its colour" % (tube, hits, looked)
    # The test can fail: without the robot the same pixels are the background.
    browser.execute_script("cannulaView.setLayer('robot', false)")
    for tube in range(3):
        hits, looked = tube_pixels(browser, tube)
        assert hits == 0, "tube %d hidden, yet %d pixels in its colour" % (tube, hits)


def test_one_configuration_has_no_time_controls(browser, pages):
    headless_view.open_page(browser, pages["one"])
    assert browser.execute_script("return cannulaView.stateCount") == 1
    assert browser.execute_script("return cannulaView.duration") == 0
    assert not browser.find_element("id", "time").is_displayed()
    assert not browser.find_element("id", "play").is_displayed()
    assert browser.execute_script("return cannulaView.setTime(5)") == 0
    assert "one configuration" in browser.find_element("id", "info").text


def test_the_slider_and_play_move_the_robot(browser, pages):
    from selenium.webdriver.common.keys import Keys

    headless_view.open_page(browser, pages["trajectory"])
    browser.execute_script("cannulaView.setLayer('airway', false)")
    duration = browser.execute_script("return cannulaView.duration")
    assert duration > 0
    assert browser.execute_script("return cannulaView.state()") == 0
    start_tip = browser.execute_script("return cannulaView.tip()")
    # The slider, moved as a user does (the keyboard's End: its last value).
    slider = browser.find_element("id", "time")
    slider.send_keys(Keys.END)
    assert browser.execute_script("return cannulaView.time()") == pytest.approx(duration)
    count = browser.execute_script("return cannulaView.stateCount")
    assert browser.execute_script("return cannulaView.state()") == count - 1
    end_tip = browser.execute_script("return cannulaView.tip()")
    moved = ((end_tip[0] - start_tip[0]) ** 2 + (end_tip[1] - start_tip[1]) ** 2) ** 0.5
    assert moved > 20, "the tip moved %.1f px on the canvas" % moved
    # At the end the tubes out of the base are drawn where they now are.
    hits, looked = tube_pixels(browser, 1)
    assert looked >= 3 and hits >= 0.8 * looked
    # The clock and the plots' cursor follow.
    assert browser.find_element("id", "clock").text == "%.2f s" % duration
    # Play from the start: time runs.
    slider.send_keys(Keys.HOME)
    assert browser.execute_script("return cannulaView.time()") == 0
    browser.find_element("id", "play").click()
    time.sleep(0.8)
    playing = browser.execute_script("return cannulaView.time()")
    browser.find_element("id", "play").click()  # pause
    assert 0 < playing <= duration
    paused = browser.execute_script("return cannulaView.time()")
    time.sleep(0.3)
    assert browser.execute_script("return cannulaView.time()") == paused


def test_the_plots_and_the_cut_away(browser, pages):
    headless_view.open_page(browser, pages["trajectory"])
    # The clearance plot draws its curve in its colour (#0072b2).
    blue = browser.execute_script(
        "const c = document.getElementById('clearance-plot'), g = c.getContext('2d');"
        "const d = g.getImageData(0, 0, c.width, c.height).data; let n = 0;"
        "for (let i = 0; i < d.length; i += 4) n += d[i] < 40 && Math.abs(d[i+1] - 114) < 40 && d[i+2] > 140;"
        "return n")
    assert blue > 50
    # The cut-away removes the airway's far half: fewer airway-coloured pixels on the canvas.
    def airway_pixels():
        return browser.execute_script(
            "cannulaView.render(); const c = document.querySelector('#view canvas');"
            "const gl = c.getContext('webgl') || c.getContext('experimental-webgl');"
            "const d = new Uint8Array(c.width * c.height * 4);"
            "gl.readPixels(0, 0, c.width, c.height, gl.RGBA, gl.UNSIGNED_BYTE, d); let n = 0;"
            "for (let i = 0; i < d.length; i += 4) n += d[i] > d[i+2] + 8 && d[i] > 150;"
            "return n")
    browser.execute_script("cannulaView.setLayer('robot', false); cannulaView.setLayer('target', false);"
                           "cannulaView.setLayer('closest', false); cannulaView.setLayer('base', false);"
                           "cannulaView.view(null, 'scene')")
    whole = airway_pixels()
    kept = []
    for u in (0.05, 0.3, 0.7, 0.95):
        browser.execute_script("cannulaView.setCut('z', arguments[0])", u)
        kept.append(airway_pixels())
    # The cut keeps what lies below it along z: more of the airway the higher it is.
    assert whole > 1000
    assert kept == sorted(kept) and kept[0] < kept[-1]
    assert kept[1] < 0.5 * whole
    browser.execute_script("cannulaView.setCut('off', 0)")
    assert airway_pixels() == whole


def voxel_pixels(browser):
    """Pixels of the obstacles' grey (blue a little above red and green) on the canvas."""
    return browser.execute_script(
        "cannulaView.render(); const c = document.querySelector('#view canvas');"
        "const gl = c.getContext('webgl'); const d = new Uint8Array(c.width * c.height * 4);"
        "gl.readPixels(0, 0, c.width, c.height, gl.RGBA, gl.UNSIGNED_BYTE, d); let n = 0;"
        "for (let i = 0; i < d.length; i += 4) { const r = d[i], g = d[i+1], b = d[i+2];"
        " n += b > r + 3 && b > g - 2 && r < 200 && Math.abs(r - g) < 20; } return n")


def test_octree_voxels_and_obstacles_far_from_the_origin_are_drawn(browser, pages):
    def grey(page):
        headless_view.open_page(browser, page)
        browser.execute_script("for (const l of ['robot', 'base', 'closest']) cannulaView.setLayer(l, false);"
                               "cannulaView.view([1, 1, 1], 'robot')")
        return voxel_pixels(browser)
    # The scene lies 300 mm from the world origin, out of the view: the voxels are drawn all the
    # same, alone and beside a mesh obstacle.
    octree, box, both = grey(pages["octree"]), grey(pages["box"]), grey(pages["both"])
    assert octree > 100 and box > 20, (octree, box)
    assert both > box + 0.5 * octree, (octree, box, both)
    # Hidden, nothing of that grey is left: what was counted was the obstacles.
    browser.execute_script("cannulaView.setLayer('obstacles', false)")
    assert voxel_pixels(browser) == 0
    # The same robot with no environment: no obstacle grey, and the info line says so (as
    # `cannula check` does) instead of an infinite clearance.
    assert grey(pages["bare"]) == 0
    info = browser.find_element("id", "info").text
    assert "no obstacles in the scene" in info and "\u221e" not in info, info


def test_dragging_orbits_the_camera(browser, pages):
    from selenium.webdriver.common.action_chains import ActionChains

    headless_view.open_page(browser, pages["one"])
    canvas = browser.find_element("css selector", "#view canvas")
    for dx, dy in ((150, 0), (0, 60)):
        before = browser.execute_script("return cannulaView.tip()")
        ActionChains(browser).move_to_element(canvas).click_and_hold().move_by_offset(dx, dy) \
            .release().perform()
        after = browser.execute_script("return cannulaView.tip()")
        moved = ((after[0] - before[0]) ** 2 + (after[1] - before[1]) ** 2) ** 0.5
        assert moved > 5, "a drag of (%d, %d) px moved the tip %.1f px" % (dx, dy, moved)
