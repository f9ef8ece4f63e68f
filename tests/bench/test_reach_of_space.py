"""bench/reach_of_space.sh on the shipped synthetic bronchial tree: one design search per task, a
task whose target lies outside the lumen never solved, the rows in file order."""
import json
import math
import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "bench", "reach_of_space.sh")
TREE = os.path.join(ROOT, "environments", "airways")
CLI = os.environ.get("CANNULA_CLI")

pytestmark = pytest.mark.skipif(not CLI, reason="needs CANNULA_CLI, the cannula binary")


def task_file(tmp_path):
    """The tree's first task, and a copy whose target is 60 mm from it, sideways to the base's
    axis, where the tree has no airway (outside the lumen). The mesh is named relative to the
    task file, as in the shipped files."""
    doc = json.load(open(os.path.join(TREE, "bronchial_tree_tasks.json")))
    first = doc["tasks"][0]
    outside = json.loads(json.dumps(first))
    outside["id"] = "outside"
    # The base's y axis (second column of the rotation): perpendicular to the tube's axis.
    y = [first["base_pose"][r][1] for r in range(3)]
    assert math.isclose(math.sqrt(sum(c * c for c in y)), 1.0, abs_tol=1e-6)
    outside["target"] = [first["target"][k] + 60.0 * y[k] for k in range(3)]
    doc["tasks"] = [first, outside]
    os.symlink(os.path.join(TREE, "bronchial_tree.stl"), tmp_path / "tree.stl")
    doc["mesh"] = "tree.stl"
    path = tmp_path / "tasks.json"
    path.write_text(json.dumps(doc))
    return str(path), first["id"]


def rows(out):
    with open(os.path.join(out, "reach.jsonl")) as f:
        return [json.loads(line) for line in f]


def test_one_search_per_task_and_a_target_outside_the_lumen_never_solved(tmp_path):
    tasks, first = task_file(tmp_path)
    out = str(tmp_path / "reach")
    args = ["bash", SCRIPT, tasks, out, "--time", "0", "--generations", "1", "--parallel", "2",
            "--build-dir", os.path.dirname(CLI)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    got = rows(out)
    assert [g["id"] for g in got] == [first, "outside"]

    # Each search saw its own task alone, the mesh made absolute.
    for g in got:
        one = json.load(open(os.path.join(out, g["id"], "task.json")))
        assert [t["id"] for t in one["tasks"]] == [g["id"]]
        assert one["mesh"] == str(tmp_path / "tree.stl")

    # The target outside the lumen: screened out of every design, never planned.
    assert got[1]["search_solved"] is False
    assert got[1]["furthest"] == "target_outside_lumen"
    assert got[1]["tasks_status"] != "solved"
    assert got[1]["tasks_reason"] == "target_outside_lumen"
    # The tree's first task (wide bronchi, 24.5 mm of centreline): the search's design solves
    # it, and so does the planner run on that design.
    assert got[0]["search_solved"] is True
    assert got[0]["furthest"] == "solved"
    assert got[0]["tasks_status"] == "solved"
    assert got[0]["evaluations"] > 0
    assert "search: 1; its design's plan (cannula tasks, 5 s): 1" in r.stdout

    # --summary runs nothing and gives the same rows.
    os.remove(os.path.join(out, "reach.jsonl"))
    r = subprocess.run(args + ["--summary"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert rows(out) == got


def test_a_file_with_a_repeated_id_is_refused_and_nothing_is_run(tmp_path):
    doc = json.load(open(os.path.join(TREE, "bronchial_tree_tasks.json")))
    doc["tasks"] = [doc["tasks"][0], doc["tasks"][0]]
    doc["mesh"] = os.path.join(TREE, "bronchial_tree.stl")
    path = tmp_path / "tasks.json"
    path.write_text(json.dumps(doc))
    out = tmp_path / "reach"
    r = subprocess.run(["bash", SCRIPT, str(path), str(out), "--build-dir", os.path.dirname(CLI)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "expected a unique id" in r.stderr
    assert not (out / "reach.jsonl").exists()
    assert not (out / doc["tasks"][0]["id"]).exists()
