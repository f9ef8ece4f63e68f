"""cannula: concentric-tube robot kinematics, planning and validation, from Python.

The C++ library's API with numpy arrays in and out. Units are SI everywhere (m, rad, s):
robot and scene files keep their own length units, converted when read. Kinematic quantities
(tip positions, backbones, Jacobians, IK targets) are in the robot's base frame; planning
targets, trajectories and scene checks are in the scene's world frame (the meshes' frame).

    import cannula
    robot = cannula.load_robot("environments/robots/three_tube.yaml")
    fk = robot.forward_kinematics(translation=[...], rotation=[...])   # m, rad
    scene = cannula.load_scene("environments/airways/bronchial_tree_bronchial.yaml")
    result = cannula.plan(scene, target=[...], time=1.0, seed=1)
    result.trajectory().write_json("t.json")
    cannula.validate(scene, "t.json").valid

Errors: a broken precondition (a vector of the wrong size, NaN, a file that does not load)
raises cannula.Error (a ValueError) with the C++ message, which names the input and the
problem. Expected outcomes (a configuration outside the joint limits, an unreachable target, no
path in time, a snap) are statuses of the returned objects, never exceptions. Values that load
but make no physical sense (a modulus in GPa as Pa, a mesh out of scale with the robot, an
outlier among snap measurements) are warned as cannula.PlausibilityWarning (a UserWarning: the
warnings module filters it, or turns it into an error), as the command line prints
"cannula: warning: ...".

Threads: calls that may run long release the GIL; Robot and Scene objects are immutable and may
be shared by any number of Python threads. Ctrl-C (SIGINT) stops plan, run_tasks and
design_robot within a fraction of a second (a generation, for design_robot) and raises
KeyboardInterrupt once the call returns, when they are called from Python's main thread.

Pickling (for Dask and multiprocessing): Robot exactly, Scene by reference to its files, Task,
Trajectory through its JSON, PlanResult with every field (its scene as Scene pickles), and the
module's functions by name.

cannula.distributed runs task files and design evaluations on a Dask cluster.
"""
from ._cannula import (  # noqa: F401
    DesignObjective,
    Error,
    ForwardKinematics,
    IkSolver,
    PlanResult,
    PlausibilityWarning,
    Robot,
    Scene,
    Task,
    Trajectory,
    load_robot,
    load_scene,
    load_tasks,
    parse_scene,
    plan,
    planner_names,
    read_trajectory,
    run_tasks,
    task_seed,
    validate,
    write_view,
    export_tubes,
    read_snap_data,
    fit_bifurcation,
    calibrate_shape,
    check_task_options,
    design_robot,
)

import functools as _functools
import os as _os
import warnings as _warnings


def _by_name(function):
    """The extension's module function as a function of this package: the same call and
    documentation, and picklable by name (pickle and Dask send it as `cannula.<name>`; the
    extension's own functions do not pickle)."""

    @_functools.wraps(function)
    def call(*args, **kwargs):
        return function(*args, **kwargs)

    call.__module__ = __name__
    call.__qualname__ = function.__name__
    return call


for _name in ("load_robot", "load_scene", "load_tasks", "parse_scene", "plan", "planner_names",
              "read_trajectory", "run_tasks", "task_seed", "validate", "write_view",
              "export_tubes", "read_snap_data", "fit_bifurcation", "calibrate_shape",
              "check_task_options", "design_robot"):
    globals()[_name] = _by_name(globals()[_name])
del _name


def _rewarned(call, frames):
    """call(), its warnings re-warned `frames` frames above the function that calls this one, so
    that a PlausibilityWarning points at the user's line, not at this package's (and the user's
    filters, "error" included, apply as they are)."""
    with _warnings.catch_warnings(record=True) as caught:
        _warnings.simplefilter("always")
        result = call()
    for w in caught:
        _warnings.warn(w.message, w.category, stacklevel=2 + frames)
    return result


def airway_scene(robot_path, mesh_path, mesh_unit="mm"):
    """The scene `cannula tasks` plans a task file in: the robot file `robot_path` at the world
    origin in a lumen made of the mesh `mesh_path` (in `mesh_unit`: m, cm, mm, um or in; the
    scene's length unit too). Each task's
    base pose is applied with run_tasks (or Scene.with_base)."""
    return _airway_scene(robot_path, mesh_path, mesh_unit)


def _airway_scene(robot_path, mesh_path, mesh_unit):
    """airway_scene for airway_scene and task_file_scene: warnings re-warned at their caller's
    caller."""
    robot = _os.path.abspath(robot_path)
    mesh = _os.path.abspath(mesh_path)
    if not _os.path.isfile(robot):
        raise Error("robot_path: no such file: " + robot_path)
    if not _os.path.isfile(mesh):
        raise Error("mesh_path: no such file: " + mesh_path)
    text = (
        "length_unit: %s\nrobot: %s\nenvironment:\n"
        "  - {type: mesh, file: %s, length_unit: %s, role: lumen}\n"
        % (mesh_unit, _quote(robot), _quote(mesh), mesh_unit)
    )
    return _rewarned(lambda: parse_scene(text, "airway_scene(%s, %s)" % (robot_path, mesh_path)),
                     2)


def task_file_scene(tasks_path, robot_path, mesh_path=None, mesh_unit="mm"):
    """(scene, tasks) for a task file: its mesh (or `mesh_path`) with the robot file, and its
    tasks (list of Task), as `cannula tasks --tasks T --robot R [--mesh M]` reads them."""
    f = load_tasks(tasks_path)
    mesh = mesh_path
    if mesh is None:
        if not f["mesh"]:
            raise Error("mesh_path: required, since the task file %s names no mesh" % tasks_path)
        mesh = f["mesh"]
    return _airway_scene(robot_path, mesh, mesh_unit), f["tasks"]


def _quote(path):
    return '"' + path.replace("\\", "\\\\").replace('"', '\\"') + '"'
