"""Calibration and design bindings: known answers from synthetic data, equal to the CLI's."""
import json
import math
import pathlib
import warnings

import numpy as np
import pytest

import cannula
from conftest import path

SEED = path("environments", "robots", "seed_prototype.yaml")


def snap_angle(beta, overlap):
    lam = -beta * overlap
    return math.acos(-1.0 / lam) + math.sqrt(lam * lam - 1.0)


def test_bifurcation_fit_recovers_beta_and_equals_the_cli(cli, tmp_path):
    beta = -33.6898799553526
    overlaps = np.array([0.045 + 0.006 * k for k in range(8)])
    angles = np.array([snap_angle(beta, l) + math.radians(1.5 if k % 2 else -1.5)
                       for k, l in enumerate(overlaps)])
    f = cannula.fit_bifurcation(overlaps, angles)
    assert f["status"] == "ok"
    assert f["beta"] == pytest.approx(beta, rel=0.02)
    assert f["ci"][0] < beta < f["ci"][1] and f["beta_se"] > 0
    assert f["cessation_overlap"] == pytest.approx(1.0 / abs(f["beta"]), rel=1e-12)
    data = tmp_path / "snaps.csv"
    data.write_text("overlap_mm,angle_deg\n" + "".join(
        "%.17g,%.17g\n" % (l * 1e3, math.degrees(a)) for l, a in zip(overlaps, angles)))
    l, a = cannula.read_snap_data(str(data))
    np.testing.assert_allclose(l, overlaps, rtol=1e-15)
    np.testing.assert_allclose(a, angles, rtol=1e-15)
    _, j = cli("calibrate", "bifurcation", "--data", str(data))
    assert j["beta"] == pytest.approx(f["beta"], rel=1e-12)
    with pytest.raises(cannula.Error, match="same number"):
        cannula.fit_bifurcation(overlaps, angles[:3])


def test_bifurcation_outliers_and_unit_slips_are_warned_as_the_cli_warns(cli, tmp_path):
    beta = -33.6898799553526
    overlaps = np.array([0.045 + 0.006 * k for k in range(8)])
    degrees = np.array([round(math.degrees(snap_angle(beta, l)) + (1.5 if k % 2 else -1.5), 1)
                        for k, l in enumerate(overlaps)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # clean data: no warning at all
        clean = cannula.fit_bifurcation(overlaps, np.radians(degrees))
    assert clean["outliers"] == [] and clean["warnings"] == []
    degrees[2] *= 10  # a typing slip
    with pytest.warns(cannula.PlausibilityWarning, match="measurement 2: an outlier"):
        f = cannula.fit_bifurcation(overlaps, np.radians(degrees))
    assert f["outliers"] == [2]
    assert abs(f["studentized_residuals"][2]) > f["outlier_threshold"]
    data = tmp_path / "slip.csv"
    data.write_text("overlap_mm,angle_deg\n" + "".join(
        "%.17g,%.17g\n" % (l * 1e3, a) for l, a in zip(overlaps, degrees)))
    _, j = cli("calibrate", "bifurcation", "--data", str(data))
    assert [o["line"] for o in j["outliers"]] == [4]  # the header is line 1
    np.testing.assert_allclose(j["studentized_residuals"], f["studentized_residuals"], rtol=1e-9)
    # The same sentences, each naming its measurement as the CLI names the file line.
    assert [w.split(": ", 1)[1] for w in f["warnings"]] == [
        w.split(": line 4: ", 1)[1] for w in j["warnings"]]
    # Overlaps in millimetres passed as metres: every one above 2 m.
    with pytest.warns(cannula.PlausibilityWarning, match="above 2 m") as record:
        cannula.fit_bifurcation(overlaps * 1e3, np.radians(degrees))
    assert sum("above 2 m" in str(w.message) for w in record) == len(overlaps)


def test_implausible_robots_and_scenes_are_warned_as_the_cli_warns(cli, tmp_path):
    shipped = path("environments", "airways", "bronchial_tree_bronchial.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the shipped files are plausible
        cannula.load_robot(SEED)
        cannula.load_scene(shipped)
    gpa = tmp_path / "gpa.yaml"
    gpa.write_text(pathlib.Path(SEED).read_text().replace("youngs_modulus: 58.0e9",
                                                          "youngs_modulus: 58.0"))
    _, j = cli("fk", "--robot", str(gpa), "--translation", "0,0", "--rotation", "0,0")
    assert j["warnings"], j
    with pytest.warns(cannula.PlausibilityWarning) as record:
        cannula.load_robot(str(gpa))
    assert [str(w.message) for w in record] == j["warnings"]
    # The caller's line is the one warned at, not the package's wrapper.
    assert record[0].filename == __file__
    scene = tmp_path / "scene.yaml"
    scene.write_text("length_unit: m\nrobot: %s\n" % gpa)
    with pytest.warns(cannula.PlausibilityWarning, match="modulus"):
        cannula.load_scene(str(scene))
    with pytest.warns(cannula.PlausibilityWarning, match="modulus"):
        cannula.parse_scene(scene.read_text(), str(scene))
    # Through the package's Python helpers too, at the caller's line.
    mesh = path("environments", "airways", "bronchial_tree.stl")
    with pytest.warns(cannula.PlausibilityWarning, match="modulus") as record:
        cannula.airway_scene(str(gpa), mesh)
    assert {w.filename for w in record} == {__file__}
    with pytest.warns(cannula.PlausibilityWarning, match="modulus") as record:
        cannula.task_file_scene(path("environments", "airways", "bronchial_tree_tasks.json"),
                                str(gpa))
    assert {w.filename for w in record} == {__file__}
    with warnings.catch_warnings():
        warnings.simplefilter("error", cannula.PlausibilityWarning)
        with pytest.raises(cannula.PlausibilityWarning):
            cannula.load_robot(str(gpa))


def test_shape_calibration_recovers_the_nominal_robot_and_the_shift(cli, tmp_path):
    # Tips of the nominal seed prototype (turned from rest) in a world frame shifted by
    # (10, -5, 30) mm: both the CLI and the bindings recover the nominal b1 and the shift.
    robot = cannula.load_robot(SEED)
    lengths = robot.tube_lengths
    shift = np.array([10.0, -5.0, 30.0])
    rows = ["kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm"]
    ends = [(100, 110), (140, 180), (150, 200), (170, 220), (180, 190), (120, 205)]
    rots = [(0, 0), (0, 60), (30, 150), (-40, 120), (90, -30), (10, 200)]
    for (e0, e1), (a0, a1) in zip(ends, rots):
        t = np.array([e0, e1]) * 1e-3 - lengths
        a = np.radians([a0, a1])
        rest = robot.turn_from_rest(t, a)
        tip = robot.forward_kinematics(t, a, psi0=rest["final_psi"]).tip_position * 1e3 + shift
        rows.append("tip,,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g"
                    % (t[0] * 1e3, a0, t[1] * 1e3, a1, *tip))
    data = tmp_path / "shape.csv"
    data.write_text("\n".join(rows) + "\n")
    c = cannula.calibrate_shape(robot, str(data))
    assert c["status"] == "ok" and c["start_frame_from"] == "nominal_model_points"
    torsion = c["torsion"]
    _, j = cli("calibrate", "shape", "--robot", SEED, "--data", str(data))
    b1 = j["torsion"]["parameters"]["b1"]["fitted"]
    k = torsion["parameter_names"].index("b1")
    assert torsion["fitted_parameters"][k] == pytest.approx(b1, rel=1e-9)
    _, p = cli("parameters", "--robot", SEED)
    assert torsion["fitted_parameters"][k] == pytest.approx(p["b1"]["nominal"], rel=1e-5)
    np.testing.assert_allclose(torsion["fitted_frame_position"] * 1e3, shift, atol=1e-5)
    assert torsion["max_tip_error_after"] < 1e-8
    # What the command line reports is here too, under the same names in SI: B_fixed only for
    # the torsion model (the torsionless model fits B: "B" used to give the nominal value
    # there), the start frame, the frame's uncertainty and the sums of distances.
    assert torsion["B_fixed"] == pytest.approx(j["torsion"]["B_fixed"], rel=1e-12)
    rigid = c["torsionless"]
    assert "B_fixed" not in rigid and "B" not in rigid
    assert rigid["fitted_parameters"][0] == pytest.approx(
        j["torsionless"]["parameters"]["B"]["fitted"], rel=1e-9)
    np.testing.assert_allclose(torsion["start_frame_position"] * 1e3,
                               j["torsion"]["start_frame"]["position_mm"], atol=1e-9)
    assert torsion["sum_of_distances_after"] * 1e3 == pytest.approx(
        j["torsion"]["sum_of_distances_mm"]["after"], rel=1e-9, abs=1e-12)
    low, high = torsion["frame_position_ci95"]
    assert np.all(low <= torsion["fitted_frame_position"] + 1e-15)
    assert np.all(torsion["fitted_frame_position"] <= high + 1e-15)
    assert torsion["frame_position_standard_errors"].shape == (3,)
    # File arguments take a pathlib.Path as well as a str.
    assert cannula.calibrate_shape(robot, data)["torsion"]["fitted_parameters"] == \
        torsion["fitted_parameters"]
    assert cannula.load_robot(pathlib.Path(SEED)).name == robot.name
    cosserat = cannula.load_robot(path("environments", "robots", "seed_prototype_cosserat.yaml"))
    with pytest.raises(cannula.Error, match="cosserat"):
        cannula.calibrate_shape(cosserat, str(data))


def test_design_search_is_deterministic_and_its_robot_scores_what_it_says():
    scene, tasks = cannula.task_file_scene(path("environments", "airways",
                                                "bronchial_tree_tasks.json"),
                                           path("environments", "robots", "bronchial.yaml"))
    few = tasks[:2]
    a = cannula.design_robot(scene, few, time=600.0, seed=3, generations=1, population=7)
    b = cannula.design_robot(scene, few, time=600.0, seed=3, generations=1, population=7)
    assert a["robot_yaml"] == b["robot_yaml"] and a["stopped_by"] == "generations"
    # Racing changes no step of the search: without it, the same robot, nothing stopped early.
    c = cannula.design_robot(scene, few, time=600.0, seed=3, generations=1, population=7,
                             prune=False)
    assert c["robot_yaml"] == a["robot_yaml"] and c["pruned_evaluations"] == 0
    assert 0 <= a["pruned_evaluations"] <= a["evaluations"] and a["restarts"] == 0
    # A restart keeps the best design: one generation more, restarting after every generation
    # without a gain, never scores below the first generation's best.
    d = cannula.design_robot(scene, few, time=600.0, seed=3, generations=2, population=7,
                             restart_after=1)
    assert d["restarts"] in (0, 1) and d["score"] >= a["score"]
    assert len(a["tasks"]) == 2 and 0 <= a["solved"] <= 2
    import os
    import tempfile

    f = os.path.join(tempfile.mkdtemp(), "designed.yaml")
    open(f, "w").write(a["robot_yaml"])
    designed = cannula.load_robot(f)
    e = cannula.DesignObjective(scene, few, seed=3).evaluate(designed)
    assert e["solved"] == a["solved"] and e["score"] == pytest.approx(a["score"], rel=1e-12)
    # Per task, what was measured only: the closest tip where the reach stage ended the task,
    # the plan's clearance and margin where it was solved (0.0 read as "touching").
    for t in e["tasks"]:
        assert (t["closest_tip_distance_m"] is None) == (t["stage"] != "out_of_reach"), t
        assert (t["min_clearance_m"] is None) == (t["stage"] != "solved"), t
        assert (t["min_margin"] is None) == (t["stage"] != "solved"), t


def test_secondary_tasks_break_ties_and_leave_the_primary_outcomes_alone():
    scene, tasks = cannula.task_file_scene(path("environments", "airways",
                                                "bronchial_tree_tasks.json"),
                                           path("environments", "robots", "bronchial.yaml"))
    robot = cannula.load_robot(path("environments", "robots", "bronchial.yaml"))
    primary, secondary = tasks[:1], tasks[1:3]
    both = cannula.DesignObjective(scene, primary, seed=3, secondary_tasks=secondary).evaluate(robot)
    alone = cannula.DesignObjective(scene, primary, seed=3).evaluate(robot)
    # Task i (primary first) is seeded seed + 7919 i: the secondary ones alone, shifted.
    others = cannula.DesignObjective(scene, secondary, seed=3 + 7919).evaluate(robot)
    assert [t["stage"] for t in both["tasks"]] == [t["stage"] for t in alone["tasks"]]
    assert both["solved"] == alone["solved"]
    assert [t["stage"] for t in both["secondary"]] == [t["stage"] for t in others["tasks"]]
    assert both["secondary_solved"] == others["solved"]
    assert alone["secondary"] == [] and alone["secondary_solved"] == 0
    # solved + (secondary solved + a clearance term below 0.501) / (secondaries + 1)
    assert int(both["score"]) == both["solved"]
    fraction = (both["score"] - both["solved"]) * (len(secondary) + 1)
    assert both["secondary_solved"] <= fraction < both["secondary_solved"] + 0.501


def test_design_in_a_space_file_searches_that_space_as_the_cli_does(cli, tmp_path):
    text = open(path("environments", "design", "bronchoscope_3tube_tip_arcs.yaml")).read()
    # Tip arcs of one sign only, so every design has them (none rounds to straight).
    text = text.replace("curvature: [-150, 150]", "curvature: [-150, -20]")
    text = text.replace("curvature: [-200, 200]", "curvature: [-200, -20]")
    space = tmp_path / "space.yaml"
    space.write_text(text)
    tasks_file = path("environments", "airways", "bronchial_tree_tasks.json")
    scene, tasks = cannula.task_file_scene(tasks_file,
                                           path("environments", "robots", "bronchial.yaml"))
    few = tasks[:2]
    a = cannula.design_robot(scene, few, time=600.0, seed=3, generations=1, population=7,
                             space=str(space))
    assert a["space"] == str(space)
    assert "design space " + str(space) in a["robot_yaml"]
    # The middle and inner tubes end in a tip arc bending the other way.
    assert a["robot_yaml"].count("# tip arc: -") == 2
    f = tmp_path / "designed.yaml"
    f.write_text(a["robot_yaml"])
    designed = cannula.load_robot(str(f))
    e = cannula.DesignObjective(scene, few, seed=3, space=str(space)).evaluate(designed)
    assert e["solved"] == a["solved"] and e["score"] == pytest.approx(a["score"], rel=1e-12)
    # The CLI's search in the same space, seed and budget writes the same robot.
    few_file = tmp_path / "few.json"
    doc = json.load(open(tasks_file))
    doc["tasks"] = doc["tasks"][:2]
    few_file.write_text(json.dumps(doc))
    out = tmp_path / "cli.yaml"
    cli("design", "--tasks", str(few_file), "--mesh", path("environments", "airways", doc["mesh"]),
        "--space", str(space), "--out", str(out),
        "--seed", "3", "--time", "0", "--generations", "1", "--population", "7", "--jobs", "1")
    body = [l for l in open(out).read().splitlines() if not l.startswith("#")]
    assert body == [l for l in a["robot_yaml"].splitlines() if not l.startswith("#")]
    # The default space when none is given; a bad space file names itself.
    assert cannula.design_robot(scene, few, time=600.0, seed=3, generations=1,
                                population=7)["space"].endswith("(built in)")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("nesting_gap: 0.1", "nesting_gap: -1"))
    with pytest.raises(cannula.Error, match="bad.yaml: nesting_gap"):
        cannula.design_robot(scene, few, space=str(bad), generations=1, time=600.0)


def test_design_from_an_initial_robot_keeps_it_and_matches_the_cli(cli, tmp_path):
    tasks_file = path("environments", "airways", "bronchial_tree_tasks.json")
    scene, tasks = cannula.task_file_scene(tasks_file,
                                           path("environments", "robots", "bronchial.yaml"))
    few = tasks[:2]
    # A robot of the default space, then a search of the tip-arc space started from it.
    first = cannula.design_robot(scene, few, time=600.0, seed=3, generations=1, population=7)
    robot = tmp_path / "first.yaml"
    robot.write_text(first["robot_yaml"])
    space = path("environments", "design", "bronchoscope_3tube_tip_arcs.yaml")
    given = cannula.DesignObjective(scene, few, seed=5, space=space).evaluate(
        cannula.load_robot(str(robot)))
    a = cannula.design_robot(scene, few, time=600.0, seed=5, generations=1, population=7,
                             space=space, init=[str(robot)])
    assert a["score"] >= given["score"]
    # The CLI with --init: the same robot.
    doc = json.load(open(tasks_file))
    doc["tasks"] = doc["tasks"][:2]
    few_file = tmp_path / "few.json"
    few_file.write_text(json.dumps(doc))
    out = tmp_path / "cli.yaml"
    cli("design", "--tasks", str(few_file), "--mesh", path("environments", "airways", doc["mesh"]),
        "--space", space, "--init", str(robot), "--out", str(out),
        "--seed", "5", "--time", "0", "--generations", "1", "--population", "7", "--jobs", "1")
    body = [l for l in open(out).read().splitlines() if not l.startswith("#")]
    assert body == [l for l in a["robot_yaml"].splitlines() if not l.startswith("#")]
    # A robot of no such space is refused, naming the file.
    other = path("environments", "robots", "bronchial.yaml")
    with pytest.raises(cannula.Error, match="bronchial.yaml: not a robot of the design space"):
        cannula.design_robot(scene, few, generations=1, time=600.0, init=[other])


def test_the_objectives_budgets_are_those_of_the_cli(cli, tmp_path):
    # --goal-attempts, --goal-restarts and --plan-iterations from Python: the same score for the
    # same robot as `cannula design --compare` with the same budgets, and checked as there.
    tasks_file = path("environments", "airways", "bronchial_tree_tasks.json")
    robot_file = path("environments", "robots", "bronchial.yaml")
    scene, tasks = cannula.task_file_scene(tasks_file, robot_file)
    few = tasks[:3]
    # Budgets this small solve fewer of the ten tasks than the defaults (5 against 10).
    budgets = dict(goal_attempts=1, goal_restarts=0, plan_iterations=1)
    robot = cannula.load_robot(robot_file)
    e = cannula.DesignObjective(scene, tasks, seed=3, **budgets).evaluate(robot)
    assert e["solved"] < cannula.DesignObjective(scene, tasks, seed=3).evaluate(robot)["solved"]
    _, j = cli("design", "--tasks", tasks_file, "--out", str(tmp_path / "d.yaml"), "--time", "0",
               "--generations", "1", "--population", "7", "--seed", "3", "--goal-attempts", "1",
               "--goal-restarts", "0", "--plan-iterations", "1", "--compare", robot_file)
    assert e["score"] == pytest.approx(j["compare"]["score"]["value"], rel=1e-12)
    for bad in (dict(goal_attempts=0), dict(plan_iterations=0), dict(goal_restarts=-1)):
        with pytest.raises(cannula.Error, match=list(bad)[0]):
            cannula.DesignObjective(scene, few, seed=3, **bad)
        with pytest.raises(cannula.Error, match=list(bad)[0]):
            cannula.design_robot(scene, few, time=1.0, seed=3, **bad)
