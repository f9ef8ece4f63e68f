"""Kinematics bindings: against the command-line tool's JSON, finite differences, the batch
call, and errors."""
import math
import threading

import numpy as np
import pytest

import cannula
from conftest import path


def random_configurations(robot, count, seed=3, rotation_range=math.pi):
    """Configurations inside the joint limits, drawn around the middle of the joint space."""
    rng = np.random.default_rng(seed)
    t0, _ = robot.mid_configuration()
    lengths = robot.tube_lengths
    out = []
    while len(out) < count:
        t = t0 + rng.uniform(-0.2, 0.2, robot.tube_count) * lengths
        a = rng.uniform(-rotation_range, rotation_range, robot.tube_count)
        if robot.check_limits(t, a)[0]:
            out.append((t, a))
    return out


def test_forward_kinematics_equals_the_cli(three_tube, cli):
    for t, a in random_configurations(three_tube, 4, rotation_range=1.0):
        t_mm = ",".join("%.17g" % (v * 1e3) for v in t)
        a_deg = ",".join("%.17g" % math.degrees(v) for v in a)
        _, j = cli("fk", "--robot", path("environments", "robots", "three_tube.yaml"),
                   "--translation=" + t_mm, "--rotation=" + a_deg)
        assert j["status"] == "ok"
        # The CLI turns the robot from rest; the same state through the bindings:
        rest = three_tube.turn_from_rest(t, a)
        assert rest["status"] == "completed"
        assert rest["snapped"] == j["snapped"]
        fk = three_tube.forward_kinematics(t, a, psi0=rest["final_psi"])
        assert fk.status == "ok"
        np.testing.assert_allclose(fk.tip_position * 1e3, j["tip"]["position"], atol=1e-9)
        np.testing.assert_allclose(fk.tip_rotation, np.array(j["tip"]["rotation"]), atol=1e-12)
        np.testing.assert_allclose(np.degrees(fk.psi), j["psi_deg"], atol=1e-9)
        assert fk.stability_margin == pytest.approx(j["stability_margin"], abs=1e-12)


def test_outside_the_limits_is_a_status_not_an_exception(three_tube, cli):
    t = np.array([-0.100, -0.080, -0.060])
    a = np.zeros(3)
    fk = three_tube.forward_kinematics(t, a)
    _, j = cli("fk", "--robot", path("environments", "robots", "three_tube.yaml"),
               "--translation=-100,-80,-60", "--rotation=0,0,0", expect=(3,))
    assert fk.status == j["status"] == "outside_joint_limits"
    assert "middle" in fk.message and not fk.ok
    ok, message = three_tube.check_limits(t, a)
    assert not ok and message == fk.message
    # Nothing was computed: NaN, single and batch alike, not the base pose.
    assert np.isnan(fk.tip_position).all() and np.isnan(fk.psi).all()
    assert math.isnan(fk.stability_margin)
    b = three_tube.forward_kinematics_batch(np.array([t]), np.array([a]), tip_rotations=True)
    assert b["status"][0] == "outside_joint_limits"
    for key in ("tip_positions", "tip_rotations", "psi", "stability_margin"):
        assert np.isnan(b[key][0]).all(), key


def test_batch_equals_single_calls(three_tube):
    qs = random_configurations(three_tube, 50)
    T = np.array([q[0] for q in qs])
    R = np.array([q[1] for q in qs])
    T[7] = [np.nan, 0.0, 0.0]
    b = three_tube.forward_kinematics_batch(T, R, tip_rotations=True)
    assert "tip_rotations" not in three_tube.forward_kinematics_batch(T, R)
    assert b["tip_positions"].shape == (50, 3)
    assert b["tip_rotations"].shape == (50, 3, 3)
    assert b["psi"].shape == (50, 3) and b["stability_margin"].shape == (50,)
    for k in range(50):
        if k == 7:
            assert b["status"][k] == "outside_joint_limits" and not b["ok"][k]
            assert np.isnan(b["tip_positions"][k]).all()
            continue
        fk = three_tube.forward_kinematics(T[k], R[k])
        assert b["status"][k] == fk.status
        np.testing.assert_array_equal(b["tip_positions"][k], fk.tip_position)
        np.testing.assert_array_equal(b["tip_rotations"][k], fk.tip_rotation)
        np.testing.assert_array_equal(b["psi"][k], fk.psi)
        assert b["stability_margin"][k] == fk.stability_margin


def test_tip_jacobian_matches_finite_differences(three_tube):
    h = 1e-6
    for t, a in random_configurations(three_tube, 5, seed=11, rotation_range=1.0):
        fk = three_tube.forward_kinematics(t, a)
        J = three_tube.tip_jacobian(t, a)
        assert J.shape == (6, 6)
        for col in range(6):
            tube, is_rotation = divmod(col, 2)
            d = np.zeros(3)
            d[tube] = h
            tp, ap = (t, a + d) if is_rotation else (t + d, a)
            tm, am = (t, a - d) if is_rotation else (t - d, a)
            if not (three_tube.check_limits(tp, ap)[0] and three_tube.check_limits(tm, am)[0]):
                continue
            fp = three_tube.forward_kinematics(tp, ap, psi0=fk.psi)
            fm = three_tube.forward_kinematics(tm, am, psi0=fk.psi)
            dv = (fp.tip_position - fm.tip_position) / (2 * h)
            np.testing.assert_allclose(J[:3, col], dv, atol=1e-5 * max(1.0, np.abs(dv).max()))
            # Angular velocity: the skew part of dR R^T.
            W = (fp.tip_rotation - fm.tip_rotation) / (2 * h) @ fk.tip_rotation.T
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            np.testing.assert_allclose(J[3:, col], w, atol=1e-5 * max(1.0, np.abs(w).max()))


def test_backbone_ends_at_the_tip_and_is_spaced(three_tube):
    t, a = random_configurations(three_tube, 1, seed=5)[0]
    fk = three_tube.forward_kinematics(t, a)
    pts, s = fk.backbone(spacing=1e-3, arc_length=True)
    assert pts.shape[1] == 3 and len(s) == len(pts)
    np.testing.assert_allclose(pts[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(pts[-1], fk.tip_position, atol=1e-12)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert steps.max() <= 1e-3 + 1e-12
    assert np.all(np.diff(s) > 0) and np.all(np.diff(s) <= 1e-3 + 1e-12)
    with pytest.raises(cannula.Error, match="spacing"):
        fk.backbone(spacing=1e-12)


def test_follow_path_snaps_at_the_closed_form_angle(cli):
    # The two-tube seed prototype at full overlap: turning the wire a full turn against the tube
    # snaps where the closed form of `cannula bifurcation` says (relative rotation, outer minus
    # inner).
    robot_file = path("environments", "robots", "seed_prototype.yaml")
    robot = cannula.load_robot(robot_file)
    t = np.array([-0.0935, -0.2085])
    _, b = cli("bifurcation", "--robot", robot_file, "--translation=-93.5,-208.5")
    star = math.radians(b["snap_relative_rotation_deg"])
    p = robot.follow_path((t, np.zeros(2)), (t, np.array([0.0, -2 * math.pi])), samples=50)
    assert p["status"] == "completed"
    assert p["snapped"] and len(p["snaps"]) == 1
    snap = p["snaps"][0]
    relative = snap["rotation"][0] - snap["rotation"][1]
    assert relative == pytest.approx(star, abs=math.radians(1e-3))
    assert 0.0 < snap["t"] < 1.0 and snap["margin_before"] < 0.05
    assert len(p["t"]) == 51 and p["psi"].shape == (51, 2)
    # A smaller turn never snaps, and the margin stays positive along it.
    q = robot.follow_path((t, np.zeros(2)), (t, np.array([0.0, -0.5 * star])))
    assert not q["snapped"] and np.all(q["stability_margin"] > 0)


def test_ik_reaches_a_tip_the_fk_produced(three_tube):
    t, a = random_configurations(three_tube, 1, seed=21, rotation_range=1.0)[0]
    target = three_tube.forward_kinematics(t, a).tip_position
    ik = cannula.IkSolver(three_tube, tolerance=1e-6, time_budget=float("inf"), max_restarts=200)
    r = ik.solve(target=target)
    assert r.status == "converged" and r.converged
    assert r.position_error <= 1e-6
    fk = three_tube.forward_kinematics(r.translation, r.rotation, psi0=r.psi)
    assert np.linalg.norm(fk.tip_position - target) <= 1e-6 + 1e-12
    # A target 1 m away is not reached: a status with the closest configuration, not an error.
    far = ik.solve(target=[0.0, 0.0, 1.0])
    assert far.status == "not_converged" and far.position_error > 0.5
    assert r.direction_error is None  # no direction asked


def test_a_loose_direction_tolerance_frees_the_position(three_tube):
    # As `cannula ik --direction-tolerance-deg`: this target is reached only with the tangent
    # about 28 degrees off +x. With 30 degrees allowed the position is brought home; the
    # tangent of the configuration found, recomputed, lies within them.
    target = np.array([47.12e-3, 5.29e-3, 91.78e-3])
    loose = cannula.IkSolver(three_tube, time_budget=float("inf"), max_restarts=20,
                             direction_tolerance=np.radians(30.0))
    r = loose.solve(target=target, direction=[1.0, 0.0, 0.0])
    assert r.converged and r.position_error <= 1e-6
    fk = three_tube.forward_kinematics(r.translation, r.rotation, psi0=r.psi)
    z = fk.tip_rotation[:, 2]
    off = np.arctan2(np.linalg.norm(np.cross(z, [1.0, 0.0, 0.0])), z[0])
    assert off <= np.radians(30.0) + 1e-9
    assert r.direction_error == pytest.approx(off, abs=1e-8)
    assert np.linalg.norm(fk.tip_position - target) <= 1e-6 + 1e-12


def test_ik_with_a_restart_budget_is_reproducible(three_tube):
    ik = cannula.IkSolver(three_tube, time_budget=float("inf"), max_restarts=20, seed=4)
    a = ik.solve(target=[0.0, 0.0, 1.0])
    b = ik.solve(target=[0.0, 0.0, 1.0])
    assert a.restarts == b.restarts == 20
    np.testing.assert_array_equal(a.translation, b.translation)
    np.testing.assert_array_equal(a.rotation, b.rotation)


def test_errors_carry_the_cpp_message(three_tube, tmp_path):
    with pytest.raises(cannula.Error, match="no_such_robot.yaml"):
        cannula.load_robot(str(tmp_path / "no_such_robot.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("length_unit: mm\ntubes:\n  - {name: a, youngs_modulus: 1}\n")
    with pytest.raises(cannula.Error, match="bad.yaml"):
        cannula.load_robot(str(bad))
    with pytest.raises(cannula.Error, match="rotation: expected 3 values"):
        three_tube.forward_kinematics([-0.1, -0.05, -0.02], [0.0, 0.0])
    with pytest.raises(cannula.Error, match="non-finite"):
        three_tube.forward_kinematics([-0.1, float("nan"), -0.02], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError):  # cannula.Error is a ValueError
        three_tube.tip_jacobian([-0.1, -0.05, -0.02], [0.0, 0.0, 0.0], frame="world")
    with pytest.raises(cannula.Error, match=r"translations, rotations.*got shapes \(4, 3\) and "
                                            r"\(5, 3\)$"):
        three_tube.forward_kinematics_batch(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(cannula.Error, match=r"got shapes \(3,\) and \(2, 3\)$"):
        three_tube.forward_kinematics_batch(np.zeros(3), np.zeros((2, 3)))


def test_batch_calls_from_several_threads_equal_the_serial_ones(three_tube):
    qs = random_configurations(three_tube, 400, seed=8)
    T = np.array([q[0] for q in qs])
    R = np.array([q[1] for q in qs])
    serial = three_tube.forward_kinematics_batch(T, R)
    results = [None] * 4

    def work(i):
        results[i] = three_tube.forward_kinematics_batch(T, R)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for r in results:
        np.testing.assert_array_equal(r["tip_positions"], serial["tip_positions"])
        np.testing.assert_array_equal(r["psi"], serial["psi"])


def test_ik_solver_refuses_options_it_could_never_meet(three_tube):
    for kwargs, needle in ((dict(direction_tolerance=-1.0), "direction_tolerance"),
                           (dict(direction_tolerance=4.0), "direction_tolerance"),
                           (dict(min_margin=float("nan")), "min_margin"),
                           (dict(min_margin=2.0), "min_margin")):
        with pytest.raises(cannula.Error, match=needle):
            cannula.IkSolver(three_tube, **kwargs)
    cannula.IkSolver(three_tube, min_margin=0.5)  # a margin in [0, 1] is fine


def test_the_cosserat_integration_error_is_the_clis(cli):
    file = path("environments", "robots", "seed_prototype_cosserat.yaml")
    rod = cannula.load_robot(file)
    t, a = rod.mid_configuration()
    a = np.array([0.3, -0.4])
    _, j = cli("fk", "--robot", file, "--translation=" + ",".join("%.17g" % (v * 1e3) for v in t),
               "--rotation=" + ",".join("%.17g" % math.degrees(v) for v in a))
    assert j["status"] == "ok" and j["integration_error"] > 0
    rest = rod.turn_from_rest(t, a)
    fk = rod.forward_kinematics(t, a, psi0=rest["final_psi"])
    assert fk.integration_error() == pytest.approx(j["integration_error"] * 1e-3, rel=1e-9)
    # The closed-form models have none; a result outside the limits has nothing to estimate.
    seed = cannula.load_robot(path("environments", "robots", "seed_prototype.yaml"))
    assert seed.forward_kinematics(t, a).integration_error() == 0.0
    outside = rod.forward_kinematics(t + 1.0, a)
    assert outside.status == "outside_joint_limits"
    with pytest.raises(cannula.Error, match="integration_error"):
        outside.integration_error()


def test_every_property_and_method_says_what_it_is():
    # pybind11 writes a bare signature for what has no docstring: each public name carries one.
    missing = []
    for name, cls in vars(cannula).items():
        if not isinstance(cls, type) or not cls.__module__.startswith("cannula"):
            continue
        for attr, member in vars(cls).items():
            if attr.startswith("_"):
                continue
            doc = (getattr(member, "__doc__", None) or "").strip()
            lines = [l for l in doc.splitlines() if l.strip()]
            bare = isinstance(member, property) and not doc or (
                not isinstance(member, property) and len(lines) < 2)
            if bare:
                missing.append(name + "." + attr)
    assert missing == []


def test_robots_pickle_to_the_same_model_bit_for_bit():
    # Every shipped robot (the three torsion models, rotation limits bounded and unbounded,
    # transmissions given and defaulted): the copy's FK, Jacobian and margin equal the
    # original's exactly, and it needs no robot file.
    import pickle

    for name in ("seed_prototype.yaml", "seed_prototype_cosserat.yaml", "three_tube.yaml",
                 "bronchial.yaml"):
        robot = cannula.load_robot(path("environments", "robots", name))
        copy = pickle.loads(pickle.dumps(robot))
        assert (copy.name, copy.torsion, copy.tube_names) == (robot.name, robot.torsion,
                                                              robot.tube_names)
        np.testing.assert_array_equal(copy.tube_lengths, robot.tube_lengths)
        for t, a in random_configurations(robot, 3, seed=5, rotation_range=1.0):
            f, g = robot.forward_kinematics(t, a), copy.forward_kinematics(t, a)
            assert f.status == g.status == "ok"
            np.testing.assert_array_equal(f.tip_position, g.tip_position)
            np.testing.assert_array_equal(f.psi, g.psi)
            assert f.stability_margin == g.stability_margin
            np.testing.assert_array_equal(robot.tip_jacobian(t, a), copy.tip_jacobian(t, a))
        # The limits came along: a rotation beyond a bounded limit is refused by both.
        t, _ = robot.mid_configuration()
        a = np.full(robot.tube_count, 100.0)
        assert robot.check_limits(t, a) == copy.check_limits(t, a)
    with pytest.raises(cannula.Error, match="pickled Robot"):
        cannula.Robot.__new__(cannula.Robot).__setstate__((99,))
