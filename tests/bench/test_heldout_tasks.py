"""bench/heldout_tasks.py on a synthetic centreline whose answers follow from its geometry."""
import json
import math
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "bench", "heldout_tasks.py")


def tree():
    """A trachea (radius 6 mm) down -z for 100 mm, then two bronchi of 90 mm each leaving at
    +-30 degrees from the vertical, narrowing linearly from 3 to 1.3 mm, and a thin side branch
    (radius 0.8 mm) that no site may use. Nodes 1 mm apart."""
    nodes, edges = [], []

    def add(xyz, r, parent):
        nodes.append({"xyz": list(xyz), "radius": r, "parent": parent, "dist_to_root_mm": 0.0})
        k = len(nodes) - 1
        if parent >= 0:
            a, b = sorted((parent, k))
            edges.append([a, b, math.dist(nodes[parent]["xyz"], xyz)])
        return k

    last = add((0.0, 0.0, 0.0), 6.0, -1)
    for i in range(1, 101):
        last = add((0.0, 0.0, -float(i)), 6.0, last)
    fork = last
    ends = []
    for sign in (-1.0, 1.0):
        prev = fork
        d = (sign * math.sin(math.radians(30)), 0.0, -math.cos(math.radians(30)))
        for i in range(1, 91):
            p = (d[0] * i, 0.0, -100.0 + d[2] * i)
            prev = add(p, 3.0 - 1.7 * i / 90.0, prev)
        ends.append(prev)
    prev = fork
    for i in range(1, 30):
        prev = add((0.0, float(i), -100.0), 0.8, prev)
    return {"units": "mm", "root": 0, "nodes": nodes, "edges": edges}, ends


@pytest.fixture()
def made(tmp_path):
    cl, ends = tree()
    site = cl["nodes"][ends[0]]["xyz"]  # the end of the -x bronchus
    tasks = {"patient": "synth", "units": "mm", "mesh": "airway.stl",
             "tasks": [{"id": "synth_start1_30mm", "site": site, "target": site,
                        "base_pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]}
    (tmp_path / "tasks.json").write_text(json.dumps(tasks))
    (tmp_path / "centreline.json").write_text(json.dumps(cl))
    out = tmp_path / "held.json"
    run = subprocess.run([sys.executable, SCRIPT, str(tmp_path / "tasks.json"),
                          str(tmp_path / "centreline.json"), str(out), "--sites", "3"],
                         check=True, capture_output=True, text=True)
    (tmp_path / "summary.txt").write_text(run.stdout)
    return cl, ends, site, json.loads(out.read_text()), tmp_path


def test_sites_are_new_wide_enough_and_as_deep(made):
    cl, ends, site, doc, tmp = made
    assert doc["mesh"] == str(tmp / "airway.stl")  # made absolute
    sites = {tuple(t["site"]) for t in doc["tasks"]}
    assert 1 <= len(sites) <= 3
    # The file's site is 190 mm from the root: only nodes that deep qualify, i.e. the far end of
    # the +x bronchus (the -x end is within 10 mm of the file's site); radius >= 1.2 everywhere.
    for s in sites:
        assert math.dist(s, site) >= 10.0
        k = min(range(len(cl["nodes"])), key=lambda j: math.dist(cl["nodes"][j]["xyz"], s))
        assert cl["nodes"][k]["radius"] >= 1.2
        assert cl["nodes"][k]["xyz"][0] > 0  # the other bronchus
    for a in sites:
        for b in sites:
            assert a == b or math.dist(a, b) >= 10.0
    assert len({t["id"] for t in doc["tasks"]}) == len(doc["tasks"])
    # The summary line counts the tasks written and the sites that kept one.
    assert (tmp / "summary.txt").read_text().strip() == "%s: %d tasks at %d sites" % (
        tmp / "held.json", len(doc["tasks"]), len(sites))


def test_bases_lie_at_the_depths_in_the_trachea_rule_and_frames_follow_the_path(made):
    cl, ends, site, doc, tmp = made
    depths = sorted({t["difficulty_level_mm"] for t in doc["tasks"]})
    assert depths == [45.0, 75.0]
    for t in doc["tasks"]:
        pose = t["base_pose"]
        origin = [pose[r][3] for r in range(3)]
        x = [pose[r][0] for r in range(3)]
        y = [pose[r][1] for r in range(3)]
        z = [pose[r][2] for r in range(3)]
        dot = lambda a, b: sum(p * q for p, q in zip(a, b))
        for a in (x, y, z):
            assert abs(dot(a, a) - 1.0) < 1e-5
        assert abs(dot(x, y)) < 1e-5 and abs(dot(x, z)) < 1e-5 and abs(dot(y, z)) < 1e-5
        cross = [y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0]]
        assert dot(cross, x) > 0.99999  # right-handed
        # The +x bronchus is 90 mm long and 2.15 mm or wider where the bases fall (45 and 15 mm
        # from the fork): both bases lie in it, at the first node at or past the depth, and z
        # points along it towards the site.
        assert t["centreline_arclength_mm"] >= t["difficulty_level_mm"]
        assert t["centreline_arclength_mm"] < t["difficulty_level_mm"] + 1.5
        d = (math.sin(math.radians(30)), 0.0, -math.cos(math.radians(30)))
        assert dot(z, d) > 0.999
        assert math.dist(origin, t["target"]) == pytest.approx(t["centreline_arclength_mm"], abs=1.5)
        assert x[1] == pytest.approx(0.0, abs=1e-6) and x[0] > 0  # RAS +x made orthogonal to z


def test_bases_move_rootward_until_the_scope_fits(tmp_path):
    cl, ends = tree()
    # Narrow the +x bronchus below 2 mm for its first 40 mm: a base there moves back to the fork.
    first = ends[0] + 1  # the +x bronchus's first node
    for k in range(first, first + 40):
        cl["nodes"][k]["radius"] = 1.5
    site = cl["nodes"][ends[0]]["xyz"]
    tasks = {"units": "mm", "tasks": [{"id": "t", "site": site, "target": site,
                                       "base_pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}]}
    (tmp_path / "tasks.json").write_text(json.dumps(tasks))
    (tmp_path / "centreline.json").write_text(json.dumps(cl))
    out = tmp_path / "held.json"
    subprocess.run([sys.executable, SCRIPT, str(tmp_path / "tasks.json"),
                    str(tmp_path / "centreline.json"), str(out)], check=True, capture_output=True)
    doc = json.loads(out.read_text())
    assert doc["tasks"]
    for t in doc["tasks"]:
        origin = [t["base_pose"][r][3] for r in range(3)]
        # At the fork or above it, in the trachea (x = 0): the only place wide enough.
        assert abs(origin[0]) < 1e-6 and origin[2] >= -100.0 - 1e-6
    # Both depths moved to the same base: the second is dropped.
    assert len(doc["tasks"]) == len({tuple(t["site"]) for t in doc["tasks"]})


def test_within_keeps_sites_near_the_task_files(tmp_path):
    cl, ends = tree()
    # Two task sites on the -x bronchus, 45 and 80 mm past the fork (145 and 180 mm from the
    # root): sites may be 145-180 mm deep, on either bronchus.
    first = ends[0] - 89  # the -x bronchus's first node, 1 mm past the fork
    near = [cl["nodes"][first + 44]["xyz"], cl["nodes"][first + 79]["xyz"]]
    tasks = {"units": "mm", "tasks": [
        {"id": "t%d" % i, "site": s, "target": s,
         "base_pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]} for i, s in enumerate(near)]}
    (tmp_path / "tasks.json").write_text(json.dumps(tasks))
    (tmp_path / "centreline.json").write_text(json.dumps(cl))
    for within in (math.inf, 20.0):
        out = tmp_path / ("held_%s.json" % within)
        subprocess.run([sys.executable, SCRIPT, str(tmp_path / "tasks.json"),
                        str(tmp_path / "centreline.json"), str(out), "--within", str(within)],
                       check=True, capture_output=True)
        sites = {tuple(t["site"]) for t in json.loads(out.read_text())["tasks"]}
        assert sites
        for s in sites:
            assert min(math.dist(s, n) for n in near) >= 10.0
            assert min(math.dist(s, n) for n in near) <= within
        # The deepest candidate comes first: the +x bronchus's end (180 mm deep) when anywhere
        # goes; within 20 mm of the task sites only the -x bronchus between them is left.
        assert any(s[0] > 0 for s in sites) == (within == math.inf)


def test_file_site_depths_add_the_files_own_sites_after_the_new_ones(tmp_path):
    cl, ends = tree()
    site = cl["nodes"][ends[0]]["xyz"]  # the end of the -x bronchus, 90 mm past the fork
    pose = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    # Two tasks at that one site (a repeated site gives its tasks once).
    tasks = {"patient": "synth", "units": "mm", "tasks": [
        {"id": "synth_start%d_30mm" % k, "site": site, "target": site, "base_pose": pose}
        for k in (1, 2)]}
    (tmp_path / "tasks.json").write_text(json.dumps(tasks))
    (tmp_path / "centreline.json").write_text(json.dumps(cl))
    docs = {}
    for extra in ([], ["--file-site-depths", "40,70"]):
        out = tmp_path / ("out%d.json" % len(extra))
        subprocess.run([sys.executable, SCRIPT, str(tmp_path / "tasks.json"),
                        str(tmp_path / "centreline.json"), str(out)] + extra,
                       check=True, capture_output=True)
        docs[len(extra)] = json.loads(out.read_text())["tasks"]
    plain, more = docs[0], docs[2]
    assert plain and more[:len(plain)] == plain  # the new sites' tasks unchanged, first
    own = more[len(plain):]
    assert [t["id"] for t in own] == ["synth_fsite1_40mm", "synth_fsite1_70mm"]
    d = (-math.sin(math.radians(30)), 0.0, -math.cos(math.radians(30)))  # the -x bronchus
    for t, depth in zip(own, (40.0, 70.0)):
        assert t["target"] == [round(v, 3) for v in site] and t["site"] == site
        assert t["difficulty_level_mm"] == depth
        # Nodes 1 mm apart along the bronchus, 2 mm wide or more up to 52 mm past the fork: the
        # base is the first node at or past `depth` mm back from the site (the next one when
        # the summed spacings round below it), on the bronchus, its z axis along the bronchus
        # towards the site.
        s = t["centreline_arclength_mm"]
        assert depth <= s < depth + 1.5
        origin = [t["base_pose"][r][3] for r in range(3)]
        assert math.dist(origin, [p - s * c for p, c in zip(site, d)]) < 1e-3
        z = [t["base_pose"][r][2] for r in range(3)]
        assert sum(p * q for p, q in zip(z, d)) > 0.999


def test_summary_counts_only_the_sites_that_kept_a_task(tmp_path):
    cl, ends = tree()
    site = cl["nodes"][ends[0]]["xyz"]  # 190 mm of centreline from the root
    pose = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    tasks = {"patient": "synth", "units": "mm", "tasks": [
        {"id": "synth_start1_30mm", "site": site, "target": site, "base_pose": pose}]}
    (tmp_path / "tasks.json").write_text(json.dumps(tasks))
    (tmp_path / "centreline.json").write_text(json.dumps(cl))
    for depths in ("40", "500"):  # a path 190 mm long: no base 500 mm back
        out = tmp_path / ("out%s.json" % depths)
        run = subprocess.run([sys.executable, SCRIPT, str(tmp_path / "tasks.json"),
                              str(tmp_path / "centreline.json"), str(out),
                              "--file-site-depths", depths],
                             check=True, capture_output=True, text=True)
        doc = json.loads(out.read_text())["tasks"]
        own = [t for t in doc if "_fsite" in t["id"]]
        assert len(own) == (1 if depths == "40" else 0)
        new_sites = {t["id"].rsplit("_", 1)[0] for t in doc if "_fsite" not in t["id"]}
        assert run.stdout.strip() == "%s: %d tasks at %d sites" % (out, len(doc),
                                                                 len(new_sites) + len(own))
