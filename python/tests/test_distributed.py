"""cannula.distributed on a 2-worker LocalCluster: results equal the serial runner's, in task
order, also when a worker is lost mid-run; outputs and the command-line entry."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import cannula
from conftest import path

distributed = pytest.importorskip("dask.distributed", reason="python3-distributed is not installed")
from cannula import distributed as cd  # noqa: E402

TASKS = path("environments", "airways", "bronchial_tree_tasks.json")
ROBOT = path("environments", "robots", "bronchial.yaml")
# A budget far above what these queries need: planner and simplifier finish before any time
# check, so a task's plan depends on its seed only, not on the worker's speed.
TIME = 600.0


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def serial():
    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    rows = cannula.run_tasks(scene, tasks, time=TIME, seed=2, jobs=1)
    for r in rows:
        plan = r.pop("plan")
        r["trajectory_json"] = plan.trajectory().to_json() if plan.solved else None
    return rows


def two_task_file(folder):
    """The shipped task file's first two tasks, its mesh by absolute path, in `folder`."""
    small = folder / "two.json"
    doc = json.load(open(TASKS))
    doc["tasks"] = doc["tasks"][:2]
    doc["mesh"] = os.path.join(os.path.dirname(TASKS), doc["mesh"])
    small.write_text(json.dumps(doc))
    return small


def same(a, b):
    for key in ("index", "id", "status", "reason", "seed", "goal_states", "path_vertices",
                "trajectory_json"):
        assert a[key] == b[key], key


def test_results_equal_the_serial_runner_in_task_order(client, serial, tmp_path):
    rows = cd.plan_tasks(TASKS, ROBOT, time=TIME, seed=2, client=client, out_dir=str(tmp_path))
    assert len(rows) == len(serial) == 10
    for a, b in zip(rows, serial):
        same(a, b)
    # The outputs: one summary row per task, one trajectory per solved task, each a valid plan.
    summary = [json.loads(line) for line in open(tmp_path / "summary.jsonl")]
    assert [s["id"] for s in summary] == [r["id"] for r in rows]
    # As `cannula tasks` writes them: the seed as text (64 bits), a message column.
    assert [s["seed"] for s in summary] == [str(r["seed"]) for r in rows]
    assert open(tmp_path / "summary.csv").readline().rstrip("\n").split(",")[-2:] == [
        "message", "warnings"]
    assert all(s["warnings"] is None for s in summary)  # the shipped files are plausible
    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    for s, task in zip(summary, tasks):
        if s["status"] == "solved":
            t = str(tmp_path / s["trajectory"])
            assert cannula.validate(scene.with_base(task.world_from_base), t).valid
    assert open(tmp_path / "summary.csv").read().count("\n") == len(rows) + 1


def test_the_summary_keeps_the_warnings_of_the_scene_as_cannula_tasks_does(client, tmp_path):
    # The mm mesh read as metres: out of scale with the robot. Every row keeps the warning the
    # workers' scene gave, in the JSON lines as a list and in the CSV as its JSON text.
    import csv
    small = two_task_file(tmp_path)
    out = tmp_path / "out"
    with pytest.warns(cannula.PlausibilityWarning):  # the driver's check of the scene
        cd.plan_tasks(str(small), ROBOT, mesh_unit="m", time=2.0, seed=1, client=client,
                      out_dir=str(out), progress=False)
    summary = [json.loads(line) for line in open(out / "summary.jsonl")]
    table = list(csv.DictReader(open(out / "summary.csv")))
    assert len(summary) == len(table) == 2
    for s, t in zip(summary, table):
        assert len(s["warnings"]) == 1, s
        assert "a mesh in another length unit than the one declared?" in s["warnings"][0]
        assert json.loads(t["warnings"]) == s["warnings"]


def test_a_worker_lost_mid_run_costs_only_its_task(client, serial):
    futures, tasks = cd.submit_plan_tasks(client, TASKS, ROBOT, time=TIME, seed=2)
    # Kill the process of a worker while it holds a task: the nanny restarts it, the scheduler
    # reruns the lost task elsewhere.
    distributed.wait(futures[0])
    busy = [w for w, keys in client.processing().items() if keys]
    victim = busy[0] if busy else list(client.scheduler_info()["workers"])[0]
    try:
        client.run(os._exit, 1, workers=[victim])
    except Exception:
        pass  # the worker dies before it can answer
    rows = cd.gather_in_order(futures, [t.id for t in tasks], progress=False)
    assert victim not in client.scheduler_info()["workers"]  # it was lost (and replaced)
    for a, b in zip(rows, serial):
        same(a, b)


def test_design_evaluations_equal_the_serial_objective(client):
    robots = [ROBOT, path("environments", "robots", "three_tube.yaml")]
    results = cd.evaluate_robots(TASKS, robots, client=client, seed=1, progress=False)
    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    objective = cannula.DesignObjective(scene, tasks, seed=1)
    for r, robot in zip(results, robots):
        e = objective.evaluate(cannula.load_robot(robot))
        assert r["solved"] == e["solved"] and r["score"] == e["score"]
        assert [t["stage"] for t in r["tasks"]] == [t["stage"] for t in e["tasks"]]
    assert results[0]["solved"] >= 1


def test_the_deterministic_mode_equals_the_serial_runner_on_slow_workers(client, tmp_path):
    # Bounded by iterations, not seconds: the answers equal the serial runner's whatever the
    # workers' load (here the tasks share the workers with busy loops).
    doc = json.load(open(TASKS))
    doc["tasks"] = doc["tasks"][:4]
    doc["mesh"] = os.path.join(os.path.dirname(TASKS), doc["mesh"])
    small = tmp_path / "four.json"
    small.write_text(json.dumps(doc))
    scene, tasks = cannula.task_file_scene(str(small), ROBOT)
    serial = cannula.run_tasks(scene, tasks, time=3600.0, seed=3, jobs=1, iterations=300,
                               goal_attempts=40)
    for r in serial:
        plan = r.pop("plan")
        r["trajectory_json"] = plan.trajectory().to_json() if plan.solved else None
    assert any(r["status"] == "solved" for r in serial)
    busy = client.map(lambda k: sum(i * i for i in range(3 * 10 ** 6)), range(4), pure=False)
    futures, _ = cd.submit_plan_tasks(client, str(small), ROBOT, seed=3, iterations=300,
                                      goal_attempts=40, time=3600.0)
    rows = cd.gather_in_order(futures, [t.id for t in tasks], progress=False)
    distributed.wait(busy)
    for a, b in zip(rows, serial):
        same(a, b)
    # plan_tasks's time defaults to the safety net of `cannula tasks` with iterations.
    rows = cd.plan_tasks(str(small), ROBOT, seed=3, iterations=300, goal_attempts=40,
                         client=client, progress=False)
    for a, b in zip(rows, serial):
        same(a, b)
    with pytest.raises(cannula.Error, match="goal_attempts"):
        cd.submit_plan_tasks(client, TASKS, ROBOT, iterations=10, goal_attempts=0)


def test_scenes_and_robots_travel_to_workers_by_pickle(client):
    # A user's own Dask code can send a Scene (by its files) and a Robot (exactly) to workers:
    # the workers' checks and forward kinematics equal the client's.
    scene, _ = cannula.task_file_scene(TASKS, ROBOT)
    t, a = scene.robot.mid_configuration()

    def check(s, t, a):
        c = s.check(t, a)
        return c.valid, c.clearance

    def tip(r, t, a):
        return r.forward_kinematics(t, a).tip_position

    c = scene.check(t, a)
    assert client.submit(check, scene, t, a, pure=False).result() == (c.valid, c.clearance)
    np.testing.assert_array_equal(client.submit(tip, scene.robot, t, a, pure=False).result(),
                                  scene.robot.forward_kinematics(t, a).tip_position)


def test_plans_come_back_from_workers(client):
    # cannula.plan and cannula.run_tasks submitted as they are: their PlanResults come back
    # from the workers by pickle, equal to the client's own (the deterministic mode: bounded
    # by iterations, so the answers do not depend on the workers' speed).
    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    task = tasks[0]
    here = scene.with_base(task.world_from_base)
    local = cannula.plan(here, task.target, seed=1, iterations=300, goal_attempts=40)
    remote = client.submit(cannula.plan, here, task.target, seed=1, iterations=300,
                           goal_attempts=40, pure=False).result()
    assert remote.status == local.status == "solved"
    for a, b in zip(remote.path, local.path):
        np.testing.assert_array_equal(a, b)
    assert remote.trajectory().to_json() == local.trajectory().to_json()
    rows = client.submit(cannula.run_tasks, scene, tasks[:2], seed=1, jobs=1, iterations=300,
                         goal_attempts=40, pure=False).result()
    serial = cannula.run_tasks(scene, tasks[:2], seed=1, jobs=1, iterations=300, goal_attempts=40)
    for a, b in zip(rows, serial):
        assert a["status"] == b["status"] and a["min_margin"] == b["min_margin"]
        if b["plan"].solved:
            assert a["plan"].trajectory().to_json() == b["plan"].trajectory().to_json()


def test_command_line_entry_and_bad_input(tmp_path):
    env = dict(os.environ)
    small = two_task_file(tmp_path)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "cannula.distributed", "plan", str(small),
                        "--robot", ROBOT, "--out-dir", str(out), "--workers", "2", "--time", "5"],
                       capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode in (0, 12), p.stderr
    assert "[2/2]" in p.stderr
    assert len(open(out / "summary.csv").read().splitlines()) == 3
    bad = subprocess.run([sys.executable, "-m", "cannula.distributed", "plan", str(small),
                          "--robot", str(tmp_path / "missing.yaml"), "--out-dir",
                          str(tmp_path / "never")], capture_output=True, text=True, env=env,
                         timeout=600)
    assert bad.returncode == 2 and "missing.yaml" in bad.stderr
    assert not (tmp_path / "never").exists()
    # Out-of-range options are usage errors naming the option, in its unit (a negative seed was
    # a traceback; a negative tolerance was reported in metres).
    for option, value, says in (("--seed", "-1", "--seed"), ("--tolerance", "-1", "mm")):
        r = subprocess.run([sys.executable, "-m", "cannula.distributed", "plan", str(small),
                            "--robot", ROBOT, "--out-dir", str(tmp_path / "never"), option,
                            value], capture_output=True, text=True, env=env, timeout=600)
        assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / "never").exists()


def test_a_second_submission_gets_its_own_results_and_stale_trajectories_go(client, serial,
                                                                            tmp_path):
    # The same task file again with a clearance no state meets (50 mm): every task's start is
    # invalid, as the serial runner says. With keys shared between submissions, Dask handed the
    # second one the first one's rows.
    far = cd.plan_tasks(TASKS, ROBOT, time=TIME, seed=2, client=client, clearance=50e-3,
                        out_dir=str(tmp_path), progress=False)
    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    expected = cannula.run_tasks(scene, tasks[:1], time=TIME, seed=2, jobs=1, clearance=50e-3)
    assert expected[0]["status"] == "start_invalid"
    assert {r["status"] for r in far} == {"start_invalid"}
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".trajectory.json")]
    # A run that solves writes trajectories; a later run that solves nothing removes them.
    solved = cd.plan_tasks(TASKS, ROBOT, time=TIME, seed=2, client=client, out_dir=str(tmp_path),
                           progress=False)
    for a, b in zip(solved, serial):
        same(a, b)
    n = sum(r["status"] == "solved" for r in solved)
    assert n >= 1
    assert len([f for f in os.listdir(tmp_path) if f.endswith(".trajectory.json")]) == n
    cd.plan_tasks(TASKS, ROBOT, time=TIME, seed=2, client=client, clearance=50e-3,
                  out_dir=str(tmp_path), progress=False)
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".trajectory.json")]


def test_bad_options_and_worker_counts_are_refused_before_anything_runs(client):
    for bad, needle in ((dict(time=-1.0), "time"), (dict(planner="none"), "planner"),
                        (dict(min_margin=2.0), "min_margin")):
        with pytest.raises(cannula.Error, match=needle):
            cd.submit_plan_tasks(client, TASKS, ROBOT, **bad)
    with pytest.raises(cannula.Error, match="workers"):
        cd.plan_tasks(TASKS, ROBOT, workers=0, progress=False)
    with pytest.raises(cannula.Error, match="workers"):
        cd.evaluate_robots(TASKS, [ROBOT], workers=0, progress=False)
    with pytest.raises(cannula.Error, match="robot_paths"):
        cd.evaluate_robots(TASKS, [], progress=False)


def test_file_stems_are_those_of_cannula_tasks():
    assert cd._stem("a/b c") == "a_b_c"
    assert cd._stem(".hidden") == "_hidden"
    assert cd._stem("é") == "__"  # two UTF-8 bytes, two characters replaced
    assert cd._stem("") == "task"
    assert cd._stem("x" * 300) == "x" * 160  # a file name of at most 255 bytes with its suffix
    assert cd._stem("é" * 100) == "_" * 160
