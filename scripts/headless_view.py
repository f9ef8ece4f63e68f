#!/usr/bin/env python3
"""Opens pages written by `cannula view` in Debian's headless Chromium (python3-selenium with
chromium-driver; WebGL through SwiftShader, no GPU needed): the browser tests, the pictures in
docs/benchmarks.md and the load-time benchmark use it.

    scripts/headless_view.py still PAGE PNG [--time U] [--size WxH] [--hide LAYER ...]
                                           [--direction X,Y,Z] [--frame robot|scene]
    scripts/headless_view.py load-time PAGE [--runs N]

`still` writes a screenshot of the page at time U (a fraction of the duration, 0..1; default
1: the end), `load-time` prints one JSON object with the load times (ms from the start of
navigation to the first frame, window.cannulaView.loadMs) of N loads in one browser: the first
(a browser just started) and the median of the others."""
import argparse
import json
import os
import shutil
import statistics
import sys
import time

# Debian's paths (or the first on PATH); $CANNULA_CHROMIUM and $CANNULA_CHROMEDRIVER override.
CHROMIUM = os.environ.get("CANNULA_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = (os.environ.get("CANNULA_CHROMEDRIVER") or shutil.which("chromedriver") or
                "/usr/bin/chromedriver")
INSTALL = "apt-get install chromium chromium-driver python3-selenium"


def missing():
    """What is missing to run a headless Chromium (empty when nothing)."""
    what = []
    try:
        import selenium  # noqa: F401
    except ImportError:
        what.append("python3-selenium")
    if not os.access(CHROMIUM, os.X_OK):
        what.append("chromium (" + CHROMIUM + ")")
    if not os.access(CHROMEDRIVER, os.X_OK):
        what.append("chromium-driver (" + CHROMEDRIVER + ")")
    return what


def launch(width=1000, height=760):
    """A headless Chromium with WebGL on SwiftShader, its console log kept."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
              "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
              "--window-size=%d,%d" % (width, height), "--hide-scrollbars",
              "--force-device-scale-factor=1"):
        options.add_argument(a)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def open_page(driver, page, timeout=60.0):
    """Loads `page` (a file) and waits until its first frame is drawn; returns the console
    messages logged while it loaded."""
    driver.get("file://" + os.path.abspath(page))
    end = time.time() + timeout
    while time.time() < end:
        if driver.execute_script("return !!(window.cannulaView && window.cannulaView.ready)"):
            return driver.get_log("browser")
        if any(m["level"] == "SEVERE" for m in driver.get_log("browser")):
            break
        time.sleep(0.02)
    raise RuntimeError(page + ": the viewer did not start: " + json.dumps(driver.get_log("browser")))


def still(driver, page, png, time_fraction=1.0, hide=(), direction=None, frame="robot"):
    """Writes a screenshot of `page` at a fraction of its duration."""
    open_page(driver, page)
    driver.execute_script(
        "const v = window.cannulaView;"
        "for (const l of arguments[0]) v.setLayer(l, false);"
        "v.view(arguments[1], arguments[2]);"
        "v.setTime(arguments[3] * v.duration); v.render();",
        list(hide), direction, frame, time_fraction)
    time.sleep(0.2)  # the plots and the frame asked for by setTime
    driver.save_screenshot(png)


def load_time(driver, page, runs):
    times, arrived = [], []
    for _ in range(runs):
        driver.get("about:blank")
        open_page(driver, page)
        times.append(driver.execute_script("return window.cannulaView.loadMs"))
        # When the page's last byte had arrived: the browser's own part of the load.
        arrived.append(driver.execute_script(
            "return performance.timing.responseEnd - performance.timing.navigationStart"))
    # One frame, drawn and read back (readPixels waits for it), timed over the last page.
    frames = driver.execute_script(
        "const v = window.cannulaView, out = [];"
        "for (let k = 0; k < 7; ++k) { v.setTime((k / 6) * v.duration); const t = performance.now();"
        " v.pixel(0, 0); out.push(performance.now() - t); } return out;")
    info = driver.execute_script(
        "return {states: cannulaView.stateCount, gl: (() => { const g = document.createElement("
        "'canvas').getContext('webgl'); const e = g.getExtension('WEBGL_debug_renderer_info');"
        " return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER); })()}")
    return {"page": page, "runs": runs, "first_ms": times[0],
            "median_ms": statistics.median(times[1:]) if runs > 1 else times[0],
            "all_ms": times, "arrived_first_ms": arrived[0],
            "arrived_median_ms": statistics.median(arrived[1:]) if runs > 1 else arrived[0],
            "frame_ms": statistics.median(frames), "states": info["states"], "renderer": info["gl"],
            "browser": driver.capabilities.get("browserVersion")}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("still")
    s.add_argument("page")
    s.add_argument("png")
    s.add_argument("--time", type=float, default=1.0)
    s.add_argument("--size", default="1000x760")
    s.add_argument("--hide", nargs="*", default=[])
    s.add_argument("--direction")
    s.add_argument("--frame", default="robot", choices=["robot", "scene"])
    t = sub.add_parser("load-time")
    t.add_argument("page")
    t.add_argument("--runs", type=int, default=5)
    a = p.parse_args()
    if missing():
        sys.exit("headless_view: needs " + ", ".join(missing()) + " (" + INSTALL + ")")
    if a.command == "still":
        w, h = (int(x) for x in a.size.split("x"))
        driver = launch(w, h)
        try:
            direction = [float(x) for x in a.direction.split(",")] if a.direction else None
            still(driver, a.page, a.png, a.time, a.hide, direction, a.frame)
        finally:
            driver.quit()
    else:
        if a.runs < 1:
            sys.exit("headless_view: --runs: expected at least 1")
        driver = launch()
        try:
            print(json.dumps(load_time(driver, a.page, a.runs)))
        finally:
            driver.quit()


if __name__ == "__main__":
    main()
