"""Scene, planning, trajectory and task-runner bindings against the command-line tool."""
import base64
import json
import math
import os
import threading

import numpy as np
import pytest

import cannula
from conftest import EXAMPLE_TARGET_MM, path

SCENE = path("environments", "airways", "bronchial_tree_bronchial.yaml")
TASKS = path("environments", "airways", "bronchial_tree_tasks.json")
ROBOT = path("environments", "robots", "bronchial.yaml")
TARGET = np.array(EXAMPLE_TARGET_MM) * 1e-3


def csv(values, scale):
    return ",".join("%.17g" % (v * scale) for v in values)


def test_scene_check_equals_the_cli(bronchial_scene, cli):
    robot = bronchial_scene.robot
    rng = np.random.default_rng(2)
    lengths = robot.tube_lengths
    checked = 0
    while checked < 4:
        t = -lengths + rng.uniform(0.0, 0.08, robot.tube_count)
        t = np.maximum.accumulate(t + lengths) - lengths  # nested: each end beyond the outer one
        a = rng.uniform(-1.0, 1.0, robot.tube_count)
        if not robot.check_limits(t, a)[0]:
            continue
        checked += 1
        c = bronchial_scene.check(t, a)
        code, j = cli("check", "--scene", SCENE, "--translation=" + csv(t, 1e3),
                      "--rotation=" + csv(a, 180 / math.pi), expect=(0, 11))
        assert c.status == j["status"] == "ok"
        assert c.in_collision == j["in_collision"]
        assert c.base_inside == j["base_inside"]
        assert c.valid == j["valid"] == (code == 0)
        assert c.state_status == j["state_status"] and c.message == j["state_message"]
        assert c.collision_free == j["collision_free"]
        # (the CLI reads the state through 17-digit mm and degrees)
        assert c.stability_margin == pytest.approx(j["stability_margin"], abs=1e-6)
        # Valid as plan judges a state: clear of the walls by more than plan's 0.2 mm, a margin
        # of at least 0.05, reached from rest without a snap.
        assert c.valid == (c.collision_free and c.clearance > 0.2e-3
                           and c.stability_margin >= 0.05 and not c.snapped)
        assert c.clearance * 1e3 == pytest.approx(j["clearance"], abs=1e-9)
        assert len(c.contacts) == len(j["contacts"])


def test_scene_check_judges_a_state_as_plan_does_and_keeps_every_field():
    # 0.13 mm from the tortuous tube's wall: touching nothing, but within plan's 0.2 mm.
    scene = cannula.load_scene(path("environments", "airways", "tortuous_tube.yaml"))
    t = np.array([-130.562, -204.12, -266.225]) * 1e-3
    a = np.radians([8.505, 21.671, -2.824])
    c = scene.check(t, a)
    assert c.status == "ok" and c.collision_free and not c.valid
    assert c.state_status == "too_close" and 0 < c.clearance < 0.2e-3
    assert "within the required clearance of 0.2 mm" in c.message
    loose = scene.check(t, a, clearance=0.1e-3)
    assert loose.valid and loose.state_status == "valid" and loose.message == ""
    # The margin rule on the state's own margin: low_margin exactly when below the minimum.
    strict = scene.check(t, a, clearance=0.1e-3, min_margin=1.0)
    assert strict.state_status == ("valid" if strict.stability_margin >= 1.0 else "low_margin")
    assert strict.valid == (strict.state_status == "valid")
    # Outside the joint limits: every field is there, None where the state was not reached.
    far = scene.check(t + 1.0, a)
    assert far.status == "outside_joint_limits" and far.valid is False
    assert far.state_status == "outside_joint_limits"
    for key in ("clearance", "collision_free", "in_collision", "stability_margin", "psi",
                "contacts"):
        assert getattr(far, key) is None, key
    for kwargs in (dict(clearance=-1.0), dict(min_margin=2.0)):
        with pytest.raises(cannula.Error, match=list(kwargs)[0]):
            scene.check(t, a, **kwargs)


def test_plan_exports_what_the_cli_exports_and_validates(bronchial_scene, cli, tmp_path):
    # A budget far above what the query needs: the planner and the simplifier finish their work
    # before any time check, so two runs with one seed give one path.
    r = cannula.plan(bronchial_scene, target=TARGET, time=600.0, seed=1)
    assert r.status == "solved" and r.solved
    assert r.failure["reason"] == "none"
    translations, rotations = r.path
    assert translations.shape[1] == 3 and len(translations) >= 2
    traj = r.trajectory()
    w = traj.waypoints
    assert np.all(np.diff(w["time"]) > 0) and w["time"][0] == 0.0
    assert np.linalg.norm(w["tip_position"][-1] - TARGET) <= 1e-3
    assert traj.min_margin >= 0.05 and traj.min_clearance >= 0.2e-3 - 1e-12
    mine = tmp_path / "python.json"
    traj.write_json(str(mine))

    theirs = tmp_path / "cli.json"
    _, j = cli("plan", "--scene", SCENE, "--target=" + csv(TARGET, 1e3), "--time", "600",
               "--seed", "1", "--out", str(theirs))
    assert j["status"] == "solved"
    a = json.loads(mine.read_text())
    b = json.loads(theirs.read_text())
    assert len(a["waypoints"]) == len(b["waypoints"])
    for x, y in zip(a["waypoints"], b["waypoints"]):
        np.testing.assert_allclose(x["translation_m"], y["translation_m"], atol=1e-12)
        np.testing.assert_allclose(x["rotation_rad"], y["rotation_rad"], atol=1e-12)
        assert x["time_s"] == pytest.approx(y["time_s"], abs=1e-12)
    # Both record the query and the files the same way (the CLI adds its command line).
    np.testing.assert_allclose(a["plan"]["target"]["position_m"], b["plan"]["target"]["position_m"],
                               rtol=0, atol=1e-15)  # the CLI's went through mm
    assert a["plan"]["target"]["tolerance_m"] == b["plan"]["target"]["tolerance_m"]
    for key in ("seed", "planner", "time_s", "simplify", "clearance_m", "min_margin",
                "max_capsule_length_m", "software"):
        assert a["plan"][key] == b["plan"][key], key
    assert a["plan"]["command_line"] == []
    assert [f["role"] for f in b["plan"]["files"]] == ["scene", "robot", "environment[0]"]
    assert a["plan"]["files"] == b["plan"]["files"] and a["scene"] == b["scene"] == SCENE

    # Round trip through the file, and both validators accept it.
    back = cannula.read_trajectory(str(mine))
    for key in ("time", "translation", "rotation", "psi", "tip_position"):
        np.testing.assert_allclose(back.waypoints[key], w[key], rtol=0, atol=1e-15)
    v = cannula.validate(bronchial_scene, str(mine))
    assert v.valid and v.status == "valid" and v.waypoint == -1
    assert v.warnings == []
    assert cannula.validate(bronchial_scene, traj).valid
    # Checked against another scene file whose robot file has other contents (a comment added):
    # still valid, and both validators name the robot file with both paths, nothing else.
    robot_copy = tmp_path / "robot_copy.yaml"
    robot_copy.write_text(open(path("environments", "robots", "bronchial.yaml")).read()
                          + "# a copy\n")
    other_text = open(SCENE).read().replace(
        "robot: ../robots/bronchial.yaml", "robot: " + str(robot_copy)).replace(
        "file: bronchial_tree.stl", "file: " + path("environments", "airways", "bronchial_tree.stl"))
    other = tmp_path / "other_scene.yaml"
    other.write_text(other_text)
    w_other = cannula.validate(cannula.load_scene(str(other)), str(mine))
    assert w_other.valid
    code, jo = cli("validate", "--scene", str(other), "--trajectory", str(mine))
    assert code == 0 and jo["warnings"] == w_other.warnings
    robot_lines = [x for x in w_other.warnings if x.startswith("robot: ")]
    assert len(robot_lines) == 1 and str(robot_copy) in robot_lines[0], w_other.warnings
    assert [x.split(":")[0] for x in w_other.warnings] == ["scene", "robot"], w_other.warnings
    code, jv = cli("validate", "--scene", SCENE, "--trajectory", str(mine))
    assert code == 0 and jv["valid"]
    # A file edited to check itself less (no clearance, a 10 m target tolerance): valid, and
    # both validators say what it was judged against, each naming its own override.
    lax_doc = json.loads(mine.read_text())
    lax_doc["plan"]["clearance_m"] = 0.0
    lax_doc["plan"]["target"]["tolerance_m"] = 10.0
    lax = tmp_path / "lax.json"
    lax.write_text(json.dumps(lax_doc))
    v = cannula.validate(bronchial_scene, str(lax))
    assert v.valid and len(v.warnings) == 2, v.warnings
    assert v.warnings[0].startswith("the file's own clearance 0 mm is looser than plan's default "
                                    "0.2 mm") and "(clearance= checks against" in v.warnings[0]
    assert v.warnings[1].startswith("the file's own target tolerance 10000 mm is looser")
    code, jl = cli("validate", "--scene", SCENE, "--trajectory", str(lax))
    assert code == 0 and [x.replace("--clearance", "clearance=") for x in jl["warnings"]] == \
        v.warnings
    assert len(cannula.validate(bronchial_scene, str(lax), clearance=0.0).warnings) == 1

    # Twice as fast as allowed: both say speed_limit.
    doc = json.loads(mine.read_text())
    for wp in doc["waypoints"]:
        wp["time_s"] /= 2.0
    doc["summary"]["duration_s"] /= 2.0  # the summary must agree with the waypoints
    fast = tmp_path / "fast.json"
    fast.write_text(json.dumps(doc))
    v = cannula.validate(bronchial_scene, str(fast))
    assert not v.valid and v.status in ("speed_limit", "acceleration_limit")
    # Refused before the motion was checked: no clearance or margin is made up for it.
    assert v.min_clearance is None and v.min_margin is None
    # What is not given is what the file was made with, as on the command line: a record asking
    # for more clearance than the path keeps fails, an explicit clearance overrides it.
    doc = json.loads(mine.read_text())
    doc["plan"]["clearance_m"] = doc["summary"]["min_clearance_m"] + 0.1e-3
    strict = tmp_path / "strict.json"
    strict.write_text(json.dumps(doc))
    assert not cannula.validate(bronchial_scene, str(strict)).valid
    assert cannula.validate(bronchial_scene, str(strict), clearance=0.2e-3).valid
    code, jv = cli("validate", "--scene", SCENE, "--trajectory", str(strict), expect=(8,))
    assert not jv["valid"] and jv["checked_against"]["source"]["clearance"] == "file"
    # A Trajectory pickles and copies exactly (through its JSON document); paths may be Paths.
    import copy
    import pickle
    def same_document(a, b):
        da, db = json.loads(a.to_json()), json.loads(b.to_json())
        qa = [w["tip"].pop("quaternion_wxyz") for w in da["waypoints"]]
        qb = [w["tip"].pop("quaternion_wxyz") for w in db["waypoints"]]
        np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-15)
        assert da == db

    same_document(pickle.loads(pickle.dumps(traj)), traj)
    same_document(copy.deepcopy(traj), traj)
    assert cannula.read_trajectory(mine).to_json() == back.to_json()
    code, jv = cli("validate", "--scene", SCENE, "--trajectory", str(fast), expect=(8,))
    assert jv["status"] == v.status and jv["waypoint"] == v.waypoint


def test_a_target_inside_an_obstacle_is_refused_at_once_and_the_reason_pickles(tmp_path):
    # A 10 mm box around the target: no tip can be valid there, decided before any IK query;
    # the failure names the obstacle and comes back from pickle as it was.
    import pickle
    scene_file = tmp_path / "box.yaml"
    scene_file.write_text(
        "length_unit: mm\nrobot: %s\nbase_pose: {position: [0, 0, 0], rotation_rpy_deg: [0, 0, 0]}\n"
        "environment:\n  - {type: box, size: [10, 10, 10], pose: {position: [0, 0, 50]}, "
        "role: obstacle}\n" % path("environments", "robots", "three_tube.yaml"))
    scene = cannula.load_scene(str(scene_file))
    r = cannula.plan(scene, target=np.array([0.0, 0.0, 0.05]), time=2.0, seed=1)
    assert r.status == "unreachable"
    f = r.failure
    assert f["reason"] == "target_in_obstacle" and f["target_obstacle"] == "environment[0]"
    assert f["target_inside"] is True and f["ik_queries"] == 0
    assert f["target_wall_distance_m"] == pytest.approx(5e-3, abs=1e-9)
    assert pickle.loads(pickle.dumps(r)).failure == f


def test_unsolved_queries_say_why_as_the_cli_does(bronchial_scene, cli, tmp_path):
    outside = np.array([0.2, 0.2, 0.2])  # far outside the airway
    r = cannula.plan(bronchial_scene, target=outside, time=2.0, seed=1)
    assert not r.solved and r.status == "unreachable"
    code, j = cli("plan", "--scene", SCENE, "--target=" + csv(outside, 1e3), "--time", "2",
                  "--out", str(tmp_path / "never.json"), expect=(6,))
    assert j["status"] == r.status
    assert j["failure"]["reason"] == r.failure["reason"] == "target_outside_lumen"
    assert r.failure["target_wall_distance_m"] == pytest.approx(
        j["failure"]["target_wall_distance_m"], rel=1e-12)
    assert not os.path.exists(tmp_path / "never.json")
    with pytest.raises(cannula.Error, match="trajectory"):
        r.trajectory()
    with pytest.raises(cannula.Error, match="planner"):
        cannula.plan(bronchial_scene, target=TARGET, planner="no_such_planner")
    with pytest.raises(cannula.Error, match="target"):
        cannula.plan(bronchial_scene, target=[0.0, 0.0])
    # Counts named by the arguments' Python names, not the C++ request's fields.
    with pytest.raises(cannula.Error, match="^iterations: expected 0 .timed. or a positive"):
        cannula.plan(bronchial_scene, target=TARGET, iterations=-5)
    with pytest.raises(cannula.Error, match="^goal_attempts: expected at least 1, got 0"):
        cannula.plan(bronchial_scene, target=TARGET, iterations=10, goal_attempts=0)


def test_run_tasks_equals_the_cli_task_runner(cli, tmp_path):
    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    assert len(tasks) == 10
    rows = cannula.run_tasks(scene, tasks[:4], time=5.0, seed=3, jobs=2)
    assert [r["id"] for r in rows] == [t.id for t in tasks[:4]]
    assert [r["seed"] for r in rows] == [cannula.task_seed(3, t.id) for t in tasks[:4]]
    subset = tmp_path / "tasks.json"
    doc = json.load(open(TASKS))
    doc["tasks"] = doc["tasks"][:4]
    doc["mesh"] = os.path.join(os.path.dirname(TASKS), doc["mesh"])
    subset.write_text(json.dumps(doc))
    out = tmp_path / "out"
    code, _ = cli("tasks", "--tasks", str(subset), "--robot", ROBOT, "--out-dir", str(out),
                  "--time", "5", "--seed", "3", "--jobs", "2", "--quiet", expect=(0, 12))
    summary = [json.loads(line) for line in open(out / "summary.jsonl")]
    for mine, theirs in zip(rows, summary):
        assert mine["id"] == theirs["id"]
        assert str(mine["seed"]) == str(theirs["seed"])
        assert mine["status"] == theirs["status"]
        assert mine["reason"] == theirs["reason"]
    for mine in rows:
        if mine["status"] == "solved":
            task_scene = scene.with_base(tasks[mine["index"]].world_from_base)
            traj = mine["plan"].trajectory()
            assert cannula.validate(task_scene, traj).valid
            assert np.linalg.norm(traj.waypoints["tip_position"][-1]
                                  - tasks[mine["index"]].target) <= 1e-3


def test_plans_from_several_threads_equal_the_serial_ones(bronchial_scene):
    serial = cannula.plan(bronchial_scene, target=TARGET, time=600.0, seed=5)
    assert serial.solved
    results = [None, None]

    def work(i):
        results[i] = cannula.plan(bronchial_scene, target=TARGET, time=600.0, seed=5)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for r in results:
        assert r.solved
        np.testing.assert_array_equal(r.path[0], serial.path[0])
        np.testing.assert_array_equal(r.path[1], serial.path[1])


def test_task_pickles_and_scenes_take_other_bases(bronchial_scene):
    import pickle

    t = cannula.Task("x", np.eye(4), [0.0, 0.0, 0.1])
    u = pickle.loads(pickle.dumps(t))
    assert u.id == "x" and np.array_equal(u.world_from_base, np.eye(4))
    pose = np.eye(4)
    pose[:3, 3] = [0.01, 0.02, 0.03]
    moved = bronchial_scene.with_base(pose)
    np.testing.assert_array_equal(moved.world_from_base, pose)
    with pytest.raises(cannula.Error, match="rigid"):
        bronchial_scene.with_base(np.diag([2.0, 1.0, 1.0, 1.0]))
    # Ids as a task file has them: non-empty, each once in a run.
    with pytest.raises(cannula.Error, match="id: expected a non-empty string"):
        cannula.Task("", np.eye(4), [0.0, 0.0, 0.1])
    with pytest.raises(cannula.Error, match="'x' is used by an earlier task"):
        cannula.run_tasks(bronchial_scene, [t, u], time=0.1)


def _page_data(page):
    """The data of a viewer page: the JSON in <script id="cannula-data">."""
    text = open(page).read()
    start = text.index('<script id="cannula-data" type="application/json">')
    start = text.index(">", start) + 1
    return json.loads(text[start:text.index("</script>", start)].replace("<\\/", "</"))


def _floats(b64):
    return np.frombuffer(base64.b64decode(b64), dtype="<f4")


def test_write_view_writes_the_page_the_cli_writes(bronchial_scene, cli, tmp_path):
    traj = tmp_path / "t.json"
    _, j = cli("plan", "--scene", SCENE, "--target=" + csv(TARGET, 1e3), "--iterations", "3000",
               "--seed", "1", "--out", str(traj))
    assert j["status"] == "solved"
    theirs = tmp_path / "cli.html"
    _, v = cli("view", "--scene", SCENE, "--trajectory", str(traj), "--out", str(theirs))
    mine = tmp_path / "python.html"
    r = cannula.write_view(bronchial_scene, str(mine), trajectory=str(traj),
                           title=SCENE + ", " + str(traj))
    assert r.status == "ok" and r.states == v["states"] and r.triangles == v["triangles"]
    assert r.min_clearance == pytest.approx(1e-3 * v["min_clearance"], rel=1e-12)
    # The same page, byte for byte, from a Trajectory object too.
    assert mine.read_bytes() == theirs.read_bytes()
    again = tmp_path / "again.html"
    cannula.write_view(bronchial_scene, str(again), trajectory=cannula.read_trajectory(str(traj)),
                       title=SCENE + ", " + str(traj))
    assert again.read_bytes() == theirs.read_bytes()

    # One configuration (m, rad) against the CLI's (mm, deg): the same backbone.
    one = tmp_path / "one.html"
    r = cannula.write_view(bronchial_scene, str(one), translation=[-0.03, -0.04, -0.05],
                           rotation=[0.0, 0.5, -0.5], spacing=2e-3)
    assert r.status == "ok" and r.states == 1
    cli_one = tmp_path / "cli_one.html"
    cli("view", "--scene", SCENE, "--translation=-30,-40,-50", "--rotation",
        "0," + repr(np.degrees(0.5)) + "," + repr(np.degrees(-0.5)), "--spacing", "2",
        "--out", str(cli_one))
    a, b = _page_data(str(one)), _page_data(str(cli_one))
    np.testing.assert_allclose(_floats(a["states"]["points"]), _floats(b["states"]["points"]),
                               atol=1e-4)  # mm, float32
    # Expected outcomes are statuses; bad input raises, and neither writes the file.
    bad = tmp_path / "bad.html"
    r = cannula.write_view(bronchial_scene, str(bad), translation=[-0.03, -0.02, -0.08],
                           rotation=[0.0, 0.0, 0.0])
    assert r.status == "outside_joint_limits" and not bad.exists()
    with pytest.raises(cannula.Error, match="not both"):
        cannula.write_view(bronchial_scene, str(bad), trajectory=str(traj),
                           translation=[0, 0, 0], rotation=[0, 0, 0])
    with pytest.raises(cannula.Error, match="^spacing: expected a positive length"):
        cannula.write_view(bronchial_scene, str(bad), trajectory=str(traj), spacing=0.0)
    assert not bad.exists()


def test_export_tubes_writes_the_meshes_the_cli_writes(bronchial_scene, cli, tmp_path):
    traj = tmp_path / "t.json"
    cli("plan", "--scene", SCENE, "--target=" + csv(TARGET, 1e3), "--iterations", "3000",
        "--seed", "1", "--out", str(traj))
    duration = cannula.read_trajectory(str(traj)).waypoints["time"][-1]
    for ext in ("stl", "obj"):
        for t in (0.37 * duration, duration):  # none of the tubes is out at 0
            theirs = tmp_path / ("cli." + ext)
            _, e = cli("export", "--scene", SCENE, "--trajectory", str(traj), "--time", repr(t),
                       "--out", str(theirs))
            mine = tmp_path / ("python." + ext)
            r = cannula.export_tubes(bronchial_scene, str(mine), trajectory=str(traj), time=t)
            assert r.status == "ok"
            assert [x["triangles"] for x in r.tubes] == [x["triangles"] for x in e["tubes"]]
            np.testing.assert_allclose(np.degrees(r.psi), e["psi_deg"], atol=1e-9)
            assert mine.read_bytes() == theirs.read_bytes(), (ext, t)
    one = tmp_path / "one.glb"
    r = cannula.export_tubes(bronchial_scene, str(one), translation=[-0.03, -0.04, -0.05],
                             rotation=[0.0, 0.5, -0.5])
    assert r.status == "ok" and len(r.tubes) == 3 and one.stat().st_size > 0
    bad = tmp_path / "bad.stl"
    r = cannula.export_tubes(bronchial_scene, str(bad), translation=[-0.03, -0.02, -0.05],
                             rotation=[0.0, 0.0, 0.0])
    assert r.status == "outside_joint_limits" and not bad.exists()
    with pytest.raises(cannula.Error, match="duration"):
        cannula.export_tubes(bronchial_scene, str(bad), trajectory=str(traj), time=duration + 1)
    with pytest.raises(cannula.Error, match="expected a mesh file"):
        cannula.export_tubes(bronchial_scene, str(tmp_path / "x.txt"), trajectory=str(traj))
    # Arguments named as the caller wrote them (the library's checks name its option fields;
    # a string time was a bare RuntimeError).
    for kwargs, says in ((dict(time="1"), "^time: expected a number, got str"),
                         (dict(segments=2), "^segments: expected 3 to 1024"),
                         (dict(spacing=0.0), "^spacing: expected a positive length")):
        with pytest.raises(cannula.Error, match=says):
            cannula.export_tubes(bronchial_scene, str(bad), trajectory=str(traj), **kwargs)
    assert cannula.export_tubes(bronchial_scene, str(bad), trajectory=str(traj),
                                time=np.float32(duration / 2)).status == "ok"
    bad.unlink()
    assert not bad.exists()
    # Without a time, the trajectory's end (as the command line): the same file as time=duration.
    end = tmp_path / "end.stl"
    assert cannula.export_tubes(bronchial_scene, str(end), trajectory=traj).status == "ok"
    cannula.export_tubes(bronchial_scene, str(bad), trajectory=str(traj), time=duration)
    assert end.read_bytes() == bad.read_bytes()
    # Arguments of the wrong type name themselves (pybind11's cast error named nothing).
    with pytest.raises(cannula.Error, match="translation: expected a sequence of numbers, got str"):
        cannula.export_tubes(bronchial_scene, str(bad), translation="abc", rotation=[0, 0, 0])
    with pytest.raises(cannula.Error, match="trajectory: expected a Trajectory or the path"):
        cannula.validate(bronchial_scene, None)


class _Interrupted(Exception):
    pass


def test_outputs_may_not_overwrite_the_files_the_scene_was_made_of(tmp_path):
    # A copy of the shipped scene, its robot and its mesh: the command line refuses to write an
    # output over any of them, and so must the bindings, leaving every file as it was.
    import shutil
    for sub in ("airways", "robots"):
        (tmp_path / sub).mkdir()
    scene_file = tmp_path / "airways" / "bronchial_tree_bronchial.yaml"
    shutil.copy(SCENE, scene_file)
    shutil.copy(ROBOT, tmp_path / "robots" / "bronchial.yaml")
    shutil.copy(path("environments", "airways", "bronchial_tree.stl"), tmp_path / "airways")
    mesh = tmp_path / "airways" / "bronchial_tree.stl"
    robot = tmp_path / "robots" / "bronchial.yaml"
    before = {f: f.read_bytes() for f in (scene_file, mesh, robot)}
    scene = cannula.load_scene(str(scene_file))
    t, r = scene.robot.retracted_configuration()
    with pytest.raises(cannula.Error, match="is also the scene's environment.*may not overwrite"):
        cannula.export_tubes(scene, str(mesh), translation=t + 0.02, rotation=r)
    result = cannula.plan(scene, target=TARGET, time=600.0, seed=1)
    assert result.status == "solved"
    trajectory = result.trajectory()
    with pytest.raises(cannula.Error, match="is also the trajectory's robot file"):
        trajectory.write_csv(str(robot))
    with pytest.raises(cannula.Error, match="may not overwrite an input"):
        trajectory.write_json(str(scene_file))
    assert {f: f.read_bytes() for f in before} == before
    # Any other file is written; a trajectory read back may replace its own file.
    trajectory.write_json(str(tmp_path / "t.json"))
    cannula.read_trajectory(str(tmp_path / "t.json")).write_json(str(tmp_path / "t.json"))
    assert cannula.export_tubes(scene, str(tmp_path / "tubes.stl"), translation=t + 0.02,
                                rotation=r).status == "ok"


def test_a_signal_stops_a_long_plan_and_raises_once_it_returns(bronchial_scene):
    # A query that spends its whole budget (a tip direction the robot cannot give there): before
    # the library polled Python's signal handlers, Ctrl-C waited for the end of the budget.
    import signal
    import time

    def handler(signum, frame):
        raise _Interrupted()

    previous = signal.signal(signal.SIGINT, handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    try:
        t0 = time.perf_counter()
        timer.start()
        with pytest.raises(_Interrupted):
            cannula.plan(bronchial_scene, np.array(EXAMPLE_TARGET_MM) * 1e-3, time=60.0,
                         direction=[0.0, 0.0, 1.0], angle_tolerance=0.05)
        elapsed = time.perf_counter() - t0
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    assert elapsed < 10.0, elapsed


def test_poses_follow_the_file_formats_rule():
    # A rotation rounded to 6 decimals (1e-6 off orthonormal) loads, as from a task file; one
    # off by 1e-3 is refused with the measured deviation.
    c, s = math.cos(0.3), math.sin(0.3)
    pose = np.eye(4)
    pose[:2, :2] = np.round([[c, -s], [s, c]], 6)
    task = cannula.Task("a", pose, [0.0, 0.0, 0.1])
    r = np.asarray(task.world_from_base)[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    pose[0, 0] += 1e-3
    with pytest.raises(cannula.Error, match="deviation"):
        cannula.Task("b", pose, [0.0, 0.0, 0.1])


def test_the_deterministic_mode_gives_the_clis_plan(bronchial_scene, cli, tmp_path):
    target = [-23.546e-3, -4.941e-3, 170.494e-3]
    a = cannula.plan(bronchial_scene, target, time=60, iterations=1000, goal_attempts=50)
    b = cannula.plan(bronchial_scene, target, time=60, iterations=1000, goal_attempts=50)
    assert a.status == "solved"
    for x, y in zip(a.path, b.path):
        np.testing.assert_array_equal(x, y)
    out = tmp_path / "cli.json"
    cli("plan", "--scene", SCENE, "--target=-23.546,-4.941,170.494", "--time", "60",
        "--iterations", "1000", "--goal-attempts", "50", "--out", str(out))
    mine = a.trajectory().waypoints
    theirs = cannula.read_trajectory(str(out)).waypoints
    np.testing.assert_array_equal(mine["translation"], theirs["translation"])
    np.testing.assert_array_equal(mine["rotation"], theirs["rotation"])
    rows = cannula.run_tasks(bronchial_scene, [cannula.Task("t", bronchial_scene.world_from_base,
                                                            target)], iterations=1000)
    assert rows[0]["status"] == "solved"
    with pytest.raises(cannula.Error, match="goal_attempts"):
        cannula.plan(bronchial_scene, target, iterations=10, goal_attempts=0)
    # The clock is only a safety net in this mode: an hour unless given (as `cannula plan
    # --iterations`), so that the iterations end the query; the timed mode keeps its default.
    import json

    def budget(p):
        return json.loads(p.trajectory().to_json())["plan"]["time_s"]

    assert budget(cannula.plan(bronchial_scene, target, iterations=300, goal_attempts=20)) == 3600
    assert budget(cannula.plan(bronchial_scene, target, iterations=300, goal_attempts=20,
                               time=30.0)) == 30.0
    assert budget(cannula.plan(bronchial_scene, target, time=5.0)) == 5.0
    rows = cannula.run_tasks(bronchial_scene, [cannula.Task("t", bronchial_scene.world_from_base,
                                                            target)], iterations=300,
                             goal_attempts=20)
    assert budget(rows[0]["plan"]) == 3600


def test_scenes_pickle_by_their_files_from_any_folder(bronchial_scene, tmp_path, monkeypatch):
    # A pickled scene checks every state as the original does (the same walls, robot and base),
    # also unpickled from another working directory (its files are named absolutely), and a
    # scene made by with_base keeps its own base.
    import pickle
    import shutil

    pose = np.array(bronchial_scene.world_from_base)
    pose[:3, 3] += [0.0, 0.0, 0.004]
    moved = bronchial_scene.with_base(pose)
    states = [bronchial_scene.robot.mid_configuration(),
              bronchial_scene.robot.retracted_configuration()]
    t, a = states[0]
    states.append((t * 0.5, a + 0.3))
    blobs = [pickle.dumps(s) for s in (bronchial_scene, moved)]
    monkeypatch.chdir(tmp_path)
    for original, blob in zip((bronchial_scene, moved), blobs):
        copy = pickle.loads(blob)
        np.testing.assert_array_equal(copy.world_from_base, original.world_from_base)
        assert copy.length_unit == original.length_unit and copy.has_lumen
        for t, a in states:
            c, d = original.check(t, a), copy.check(t, a)
            assert (c.status, c.valid, c.in_collision, c.base_inside) == (d.status, d.valid,
                                                                        d.in_collision,
                                                                        d.base_inside)
            assert c.clearance == d.clearance
    # A mesh file changed after a scene was unpickled is read again, not taken from the cache.
    shutil.copy(path("environments", "airways", "bronchial_tree.stl"), tmp_path / "wall.stl")
    robot = path("environments", "robots", "bronchial.yaml")
    scene = cannula.parse_scene(
        "length_unit: mm\nrobot: %s\nenvironment:\n  - {type: mesh, file: wall.stl, role: lumen}\n"
        % robot, str(tmp_path / "scene.yaml"))
    t, a = scene.robot.mid_configuration()
    before = pickle.loads(pickle.dumps(scene)).check(t, a).clearance
    shutil.copy(path("environments", "airways", "tortuous_tube.stl"), tmp_path / "wall.stl")
    fresh = cannula.parse_scene(
        "length_unit: mm\nrobot: %s\nenvironment:\n  - {type: mesh, file: wall.stl, role: lumen}\n"
        % robot, str(tmp_path / "scene.yaml"))
    after = pickle.loads(pickle.dumps(scene)).check(t, a)
    assert before != after.clearance or after.base_inside != scene.check(t, a).base_inside
    assert after.clearance == fresh.check(t, a).clearance
    # An unchanged file is read once per process: bytes replaced behind the same size and
    # modification time are not read again (a second read would find no valid mesh).
    shutil.copy(path("environments", "airways", "bronchial_tree.stl"), tmp_path / "once.stl")
    once = cannula.parse_scene(
        "length_unit: mm\nrobot: %s\nenvironment:\n  - {type: mesh, file: once.stl, role: lumen}\n"
        % robot, str(tmp_path / "once.yaml"))
    blob = pickle.dumps(once)
    first = pickle.loads(blob).check(t, a).clearance
    stat = os.stat(tmp_path / "once.stl")
    (tmp_path / "once.stl").write_bytes(b"\xff" * stat.st_size)
    os.utime(tmp_path / "once.stl", ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert pickle.loads(blob).check(t, a).clearance == first
    with pytest.raises(cannula.Error):
        cannula.parse_scene("length_unit: mm\nrobot: %s\nenvironment:\n"
                            "  - {type: mesh, file: once.stl, role: lumen}\n" % robot,
                            str(tmp_path / "once.yaml"))
    with pytest.raises(cannula.Error, match="pickled Scene"):
        cannula.Scene.__new__(cannula.Scene).__setstate__((99,))


def test_plan_results_and_task_rows_pickle_with_all_they_answer(bronchial_scene, tmp_path,
                                                                monkeypatch):
    # A PlanResult comes back from pickle (a Dask worker's answer) with every property and the
    # trajectory it times equal to the original's, solved or not; a run_tasks row with it.
    import pickle

    solved = cannula.plan(bronchial_scene, target=TARGET, time=600.0, seed=1)
    outside = cannula.plan(bronchial_scene, target=np.array([0.2, 0.2, 0.2]), time=1.0, seed=1)
    assert solved.solved and outside.failure["reason"] == "target_outside_lumen"
    monkeypatch.chdir(tmp_path)  # the scene's files are named by absolute path
    for r in (solved, outside):
        back = pickle.loads(pickle.dumps(r))
        for name in ("status", "solved", "message", "failure", "planner", "times", "goal_states",
                     "path_length", "min_clearance", "min_margin"):
            assert getattr(back, name) == getattr(r, name), name
        for a, b in zip(back.path, r.path):
            np.testing.assert_array_equal(a, b)
        assert back.path[0].shape == r.path[0].shape
    back = pickle.loads(pickle.dumps(solved))
    assert back.trajectory().to_json() == solved.trajectory().to_json()
    fast = dict(max_speed=50e-3, max_acceleration=100e-3, backbone_spacing=1e-3)
    assert back.trajectory(**fast).to_json() == solved.trajectory(**fast).to_json()
    with pytest.raises(cannula.Error, match="trajectory"):
        pickle.loads(pickle.dumps(outside)).trajectory()

    scene, tasks = cannula.task_file_scene(TASKS, ROBOT)
    row = cannula.run_tasks(scene, tasks[:1], time=5.0, seed=1, jobs=1)[0]
    assert row["plan"].solved
    copy = pickle.loads(pickle.dumps(row))
    assert {k: v for k, v in copy.items() if k != "plan"} == \
        {k: v for k, v in row.items() if k != "plan"}
    assert copy["plan"].status == row["plan"].status == row["status"]
    assert copy["plan"].trajectory().to_json() == row["plan"].trajectory().to_json()
    # A scene made from text (airway_scene) records its robot file and its mesh, read when
    # trajectory() is called.
    import hashlib
    files = json.loads(row["plan"].trajectory().to_json())["plan"]["files"]
    mesh = cannula.load_tasks(TASKS)["mesh"]
    assert [f["role"] for f in files] == ["robot", "environment[0]"]
    assert files[0]["path"] == os.path.abspath(ROBOT)
    assert files[0]["sha256"] == hashlib.sha256(open(ROBOT, "rb").read()).hexdigest()
    files = files[1:]
    assert files[0]["path"] == os.path.abspath(mesh)
    assert files[0]["sha256"] == hashlib.sha256(open(mesh, "rb").read()).hexdigest()
    # The digest is read again once the file changes (only an unchanged file's is reused).
    import shutil
    shutil.copy(mesh, tmp_path / "wall.stl")
    own = cannula.airway_scene(ROBOT, str(tmp_path / "wall.stl"))
    plan = cannula.run_tasks(own, tasks[:1], time=5.0, seed=1, jobs=1)[0]["plan"]
    assert plan.solved
    digest = lambda: json.loads(plan.trajectory().to_json())["plan"]["files"][1]["sha256"]
    assert digest() == files[0]["sha256"]
    with open(tmp_path / "wall.stl", "ab") as f:
        f.write(b"changed")
    assert digest() == hashlib.sha256((tmp_path / "wall.stl").read_bytes()).hexdigest()
    assert digest() != files[0]["sha256"]
    with pytest.raises(cannula.Error, match="a pickled PlanResult"):
        solved.__class__.__new__(solved.__class__).__setstate__((1, 2))
    # A state of another layout version, or naming a reason this build does not know, is refused
    # (enums travel by name, so a build that numbers them otherwise cannot misread them).
    state = outside.__getstate__()
    assert state[2][0] == "unreachable" and state[2][2][0] == "target_outside_lumen"
    with pytest.raises(cannula.Error, match="this version of cannula"):
        solved.__class__.__new__(solved.__class__).__setstate__((state[0] + 1,) + state[1:])
    failure = ("target_somewhere_else",) + state[2][2][1:]
    result = state[2][:2] + (failure,) + state[2][3:]
    with pytest.raises(cannula.Error, match='failure reason "target_somewhere_else"'):
        solved.__class__.__new__(solved.__class__).__setstate__(state[:2] + (result,) + state[3:])
    # Not even of the right types: still a cannula.Error, never a crash or a cast error.
    with pytest.raises(cannula.Error, match="this version of cannula"):
        solved.__class__.__new__(solved.__class__).__setstate__((10 ** 30,) + state[1:])
    numbered = state[2][:2] + ((4,) + state[2][2][1:],) + state[2][3:]
    with pytest.raises(cannula.Error, match="failure reason: expected a name, got int"):
        solved.__class__.__new__(solved.__class__).__setstate__(state[:2] + (numbered,) + state[3:])
    # The module's functions pickle by name (what Dask's client.submit(cannula.plan, ...) sends).
    functions = [f for f in vars(cannula).values()
                 if callable(f) and not isinstance(f, type) and getattr(f, "__module__", "")
                 .startswith("cannula") and not f.__name__.startswith("_")]
    assert {f.__name__ for f in functions} >= {"plan", "run_tasks", "validate", "design_robot"}
    for f in functions:
        assert pickle.loads(pickle.dumps(f)) is f, f.__name__
