"""Planning task files and design evaluations on a Dask cluster (dask.distributed).

    python3 -m cannula.distributed plan TASKS.json --robot ROBOT.yaml [--mesh AIRWAY.stl]
        --out-dir DIR [--scheduler tcp://host:8786 | --workers 2] [--time 5] [--seed 1]
        [--iterations N --goal-attempts M]
    python3 -m cannula.distributed evaluate TASKS.json --robots A.yaml B.yaml ... [--mesh M]
        [--scheduler ... | --workers 2] [--seed 1] [--json]

or from Python:

    from cannula import distributed
    rows = distributed.plan_tasks("tasks.json", "robot.yaml", time=5.0, seed=1)
    scores = distributed.evaluate_robots("tasks.json", ["a.yaml", "b.yaml"])

What runs where. Each task (or robot) is one Dask task. A worker loads an airway scene the first
time one of its tasks needs it and keeps it (a per-process cache keyed by the robot file, the
mesh file and its unit), so a mesh is read once per worker process, not once per task. Files are
named by path: every worker must see the robot, mesh and task files at the same paths (a shared
file system, or the same copy on every machine). The client reads the task file, sends each
worker only the task (id, base pose, target), and writes the results (summary and trajectories)
itself, so the output directory need only exist on the client's machine.

Results. Each task gets the seed cannula.task_seed(seed, id), as in `cannula tasks` and
cannula.run_tasks, so a task's answer does not depend on the worker or on the order in which
tasks run; results come back in task order. Planning with a wall-clock budget (`time`) is
reproducible as long as the planner finishes its work before the budget runs out: a worker given
less CPU finds less in the same time, exactly as with the serial runner. With `iterations` (and
`goal_attempts`), the deterministic mode of run_tasks (`cannula tasks --iterations`), the budget
counts planner iterations, not seconds: every task's answer then equals the serial runner's
whatever the workers' speed or load. Design evaluations count iterations, not seconds, and equal
the serial ones exactly.

Failures. A worker lost mid-run (its process killed, its machine gone) costs only the tasks it
held: the scheduler runs them again on another worker (dask's `distributed.scheduler.
allowed-failures`, 3 by default); an exception inside a task is retried `retries` times.

Progress: one line per finished task on stderr ("[k/N] id: status (reason) in t s").
"""
import argparse
import csv
import io
import json
import math
import os
import sys
import time as _time
import uuid
import warnings

import cannula

_SCENES = {}
_OBJECTIVES = {}


def _scene(robot_path, mesh_path, mesh_unit):
    """The airway scene for these files, loaded once per worker process."""
    return _scene_and_warnings(robot_path, mesh_path, mesh_unit)[0]


def _scene_and_warnings(robot_path, mesh_path, mesh_unit):
    """(scene, warnings): the airway scene for these files, loaded once per worker process, and
    the PlausibilityWarning texts its loading gave (a mesh out of scale for a wrong mesh unit, an
    implausible robot), which each summary row keeps as `cannula tasks` keeps them."""
    key = (robot_path, mesh_path, mesh_unit)
    entry = _SCENES.get(key)
    if entry is None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", cannula.PlausibilityWarning)
            scene = cannula.airway_scene(robot_path, mesh_path, mesh_unit)
        texts = [str(w.message) for w in caught
                 if issubclass(w.category, cannula.PlausibilityWarning)]
        entry = _SCENES[key] = (scene, texts)
    return entry


def _plan_one(files, index, task, options):
    """Runs one task (the index-th of its file) on this worker (a Dask task): its summary row,
    with the trajectory JSON when solved."""
    scene, texts = _scene_and_warnings(*files)
    row = cannula.run_tasks(scene, [task], jobs=1, **options)[0]
    row["index"] = index
    row["warnings"] = texts or None
    plan = row.pop("plan")
    row["trajectory_json"] = plan.trajectory().to_json() if plan.solved else None
    return row


def _evaluate_one(files, tasks, robot_path, seed):
    """Evaluates one robot file with the design objective on this worker (a Dask task)."""
    key = (files, tuple(t.id for t in tasks), seed)
    objective = _OBJECTIVES.get(key)
    if objective is None:
        objective = cannula.DesignObjective(_scene(*files), tasks, seed=seed, jobs=1)
        _OBJECTIVES[key] = objective
    result = objective.evaluate(cannula.load_robot(robot_path))
    result["robot"] = robot_path
    return result


class _Cluster:
    """A client on the given scheduler, or on a LocalCluster made (and closed) here."""

    def __init__(self, client=None, scheduler=None, workers=2):
        from dask.distributed import Client, LocalCluster

        if client is None and not scheduler and not (isinstance(workers, int) and workers >= 1):
            raise cannula.Error("workers: expected at least 1 LocalCluster worker process, got %r"
                                % (workers,))
        self.own = []
        if client is not None:
            self.client = client
        elif scheduler:
            try:
                self.client = Client(scheduler, timeout=30)
            except OSError as e:
                raise cannula.Error("scheduler: cannot connect to %s: %s" % (scheduler, e))
            self.own.append(self.client)
        else:
            # One single-threaded process per worker: the planner's own threads are not needed,
            # and a process per worker is what a lost worker costs.
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            self.client = Client(cluster)
            self.own += [self.client, cluster]

    def __enter__(self):
        return self.client

    def __exit__(self, *exc):
        for x in self.own:
            x.close()


def gather_in_order(futures, names, progress=True):
    """The results of `futures`, in their order, waiting for all; a progress line on stderr per
    finished one (named by `names`)."""
    from dask.distributed import as_completed

    index = {f.key: k for k, f in enumerate(futures)}
    results = [None] * len(futures)
    t0 = _time.monotonic()
    for done, future in enumerate(as_completed(futures), start=1):
        k = index[future.key]
        results[k] = future.result()
        if progress:
            r = results[k]
            what = r.get("status", "")
            if r.get("reason") not in (None, "none"):
                what += " (%s)" % r["reason"]
            if "solved" in r and "status" not in r:
                what = "%d solved" % r["solved"]
            print("[%d/%d] %s: %s, %.1f s" % (done, len(futures), names[k], what,
                                             _time.monotonic() - t0), file=sys.stderr)
    return results


def submit_plan_tasks(client, tasks_path, robot_path, mesh_path=None, *, mesh_unit="mm",
                      time=None, seed=1, planner="deploy", tolerance=1e-3, clearance=0.2e-3,
                      min_margin=0.05, iterations=0, goal_attempts=200, retries=1):
    """Submits every task of a task file to `client` (a dask.distributed.Client) and returns
    (futures, tasks): one future per task, in task order, whose result is the task's row (see
    plan_tasks). The scene, the tasks and the options are checked here first
    (cannula.check_task_options), so bad input is refused before anything is submitted. Each
    submission's keys are its own (a random token in each), so a second submission of the same
    file with other options never gets the first one's results."""
    robot_path = os.path.abspath(robot_path)
    if mesh_path is None:
        mesh_path = cannula.load_tasks(tasks_path)["mesh"]
        if not mesh_path:
            raise cannula.Error("mesh_path: required, since the task file %s names no mesh"
                                % tasks_path)
    mesh_path = os.path.abspath(mesh_path)
    scene, tasks = cannula.task_file_scene(tasks_path, robot_path, mesh_path, mesh_unit)
    options = dict(time=time, seed=seed, planner=planner, tolerance=tolerance,
                   clearance=clearance, min_margin=min_margin, iterations=iterations,
                   goal_attempts=goal_attempts)
    cannula.check_task_options(scene, tasks[0], **options)
    files = (robot_path, mesh_path, mesh_unit)
    token = uuid.uuid4().hex
    futures = [client.submit(_plan_one, files, k, t, options, pure=False, retries=retries,
                             key="plan-%s-%d-%s" % (token, k, t.id))
               for k, t in enumerate(tasks)]
    return futures, tasks


def plan_tasks(tasks_path, robot_path, mesh_path=None, *, mesh_unit="mm", time=None, seed=1,
               planner="deploy", tolerance=1e-3, clearance=0.2e-3, min_margin=0.05,
               iterations=0, goal_attempts=200, client=None, scheduler=None, workers=2,
               retries=1, out_dir=None, progress=True):
    """Plans every task of a task file on a Dask cluster, as `cannula tasks` does on one machine.

    tasks_path, robot_path, mesh_path: files every worker can read at these paths (mesh_path
    defaults to the task file's `mesh`; mesh_unit m, cm, mm, um or in). time (s per task;
    default 5, or with iterations a safety net of 3600, as `cannula tasks`), seed, planner, tolerance (m),
    clearance (m), min_margin, iterations (> 0: the deterministic mode, each task bounded by
    planner iterations, not seconds) and goal_attempts: as run_tasks. client: a dask.distributed.Client to
    use; else scheduler: a scheduler address ("tcp://host:8786"); else a LocalCluster of
    `workers` processes, closed afterwards. With out_dir, writes summary.jsonl, summary.csv and
    <id>.trajectory.json per solved task there (each file atomically). Returns the rows (dicts,
    task order) of run_tasks, without `plan`, with `trajectory_json` (text or None)."""
    with _Cluster(client, scheduler, workers) as c:
        futures, tasks = submit_plan_tasks(
            c, tasks_path, robot_path, mesh_path, mesh_unit=mesh_unit, time=time, seed=seed,
            planner=planner, tolerance=tolerance, clearance=clearance, min_margin=min_margin,
            iterations=iterations, goal_attempts=goal_attempts, retries=retries)
        rows = gather_in_order(futures, [t.id for t in tasks], progress)
    if out_dir is not None:
        _write_outputs(out_dir, rows)
    return rows


def evaluate_robots(tasks_path, robot_paths, mesh_path=None, *, mesh_unit="mm", seed=1,
                    client=None, scheduler=None, workers=2, retries=1, progress=True):
    """The design objective (cannula.DesignObjective) of each robot file over a task file, one
    Dask task per robot; each worker builds the objective once and keeps it. Returns the
    evaluations (dicts with solved, score, min_clearance_m, tasks, robot) in robot order; they
    equal DesignObjective(scene, tasks, seed).evaluate(robot) run serially."""
    if not robot_paths:
        raise cannula.Error("robot_paths: expected at least one robot file, got none")
    if mesh_path is None:
        mesh_path = cannula.load_tasks(tasks_path)["mesh"]
    first = os.path.abspath(robot_paths[0])
    _, tasks = cannula.task_file_scene(tasks_path, first, mesh_path, mesh_unit)
    robots = [os.path.abspath(r) for r in robot_paths]
    for r in robots:
        cannula.load_robot(r)  # refuse a bad robot file before anything runs
    files = (first, os.path.abspath(mesh_path), mesh_unit)
    token = uuid.uuid4().hex
    with _Cluster(client, scheduler, workers) as c:
        futures = [c.submit(_evaluate_one, files, tasks, r, seed, pure=False, retries=retries,
                            key="evaluate-%s-%d" % (token, k)) for k, r in enumerate(robots)]
        return gather_in_order(futures, robot_paths, progress)


# The columns of `cannula tasks`' summary, in SI (the command line's are in mm), without its
# per-task scene files.
_COLUMNS = ["index", "id", "status", "reason", "explanation", "plan_time_s", "goal_states",
            "min_clearance_m", "min_margin", "target_error_m", "path_vertices", "seed",
            "trajectory", "message", "warnings"]


def _atomic_write(path, text):
    tmp = path + ".tmp%d" % os.getpid()
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _write_outputs(out_dir, rows):
    """The summary and the solved tasks' trajectories, as `cannula tasks` writes them: file stems
    made unique as it makes them, and a trajectory an earlier run left for a task now unsolved
    removed (it is not this run's answer)."""
    os.makedirs(out_dir, exist_ok=True)
    lines = []
    table = io.StringIO()
    w = csv.writer(table, lineterminator="\n")
    w.writerow(_COLUMNS)
    used = {"summary"}
    for k, r in enumerate(rows):
        r = dict(r)
        text = r.pop("trajectory_json")
        stem = _stem(r["id"])
        while stem in used:
            stem += "-%d" % k
        used.add(stem)
        name = "%s.trajectory.json" % stem
        r["trajectory"] = ""
        if text is not None:
            r["trajectory"] = name
            _atomic_write(os.path.join(out_dir, name), text)
        elif os.path.isfile(os.path.join(out_dir, name)):
            os.remove(os.path.join(out_dir, name))
        # A 64-bit seed as text, as `cannula tasks` writes it (JSON readers that hold numbers
        # as doubles would round it).
        r["seed"] = str(r["seed"])
        lines.append(json.dumps({k: _finite(v) for k, v in r.items()}, sort_keys=True))
        # A list (the warnings) as its JSON text, as `cannula tasks` writes non-string values.
        w.writerow([json.dumps(v) if isinstance(v, list) else v
                    for v in (_finite(r.get(k, "")) for k in _COLUMNS)])
    _atomic_write(os.path.join(out_dir, "summary.jsonl"), "\n".join(lines) + "\n")
    _atomic_write(os.path.join(out_dir, "summary.csv"), table.getvalue())


def _finite(v):
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _stem(task_id):
    """The file stem of a task id, as `cannula tasks` makes it: of its first 160 bytes, ASCII
    letters, digits, '-', '_' and (not first) '.' kept, anything else '_'."""
    out = ""
    for byte in task_id.encode("utf-8")[:160]:  # byte by byte, as the C++ runner does
        c = chr(byte)
        ok = (c.isascii() and c.isalnum()) or c in "-_" or (c == "." and out)
        out += c if ok else "_"
    return out or "task"


def _seed(text):
    """--seed: an integer from 0 to 2^64 - 1 (the C++ seeds' range)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("expected an integer, got %r" % text)
    if not 0 <= v < 2 ** 64:
        raise argparse.ArgumentTypeError("expected an integer from 0 to 2^64 - 1, got %s" % text)
    return v


def _count(least):
    """An argparse type: an integer >= least (--iterations, --goal-attempts)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError("expected an integer, got %r" % text)
        if v < least or v > 2 ** 31 - 1:
            raise argparse.ArgumentTypeError("expected an integer from %d to 2^31 - 1, got %s"
                                             % (least, text))
        return v
    return parse


def _positive_mm(text):
    """--tolerance: a finite length > 0 (mm)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("expected a length in mm, got %r" % text)
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError("expected a positive length in mm, got %s" % text)
    return v


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m cannula.distributed",
                                 description="cannula task files and design evaluations on Dask")
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("plan", "evaluate"):
        p = sub.add_parser(name)
        p.add_argument("tasks", help="task file (JSON, the `cannula tasks` format)")
        p.add_argument("--mesh", help="airway mesh (default: the task file's)")
        p.add_argument("--mesh-unit", default="mm", choices=["m", "cm", "mm", "um", "in"],
                       help="length unit of the mesh file: m, cm, mm, um or in (as `cannula "
                            "tasks --mesh-unit`; default mm)")
        p.add_argument("--seed", type=_seed, default=1, help="random seed (>= 0; default 1)")
        p.add_argument("--scheduler", help="scheduler address (default: a LocalCluster)")
        p.add_argument("--workers", type=int, default=2,
                       help="LocalCluster worker processes (>= 1; default 2)")
        p.add_argument("--quiet", action="store_true", help="no progress lines")
        if name == "plan":
            p.add_argument("--robot", required=True, help="robot file (YAML)")
            p.add_argument("--out-dir", required=True,
                           help="folder for one trajectory per solved task and the summaries "
                                "(as `cannula tasks --out-dir`, without its per-task scene "
                                "files)")
            p.add_argument("--time", type=float, default=None,
                           help="s per task (default 5; with --iterations a safety net, 3600)")
            p.add_argument("--planner", default="deploy",
                           help="planner name (default deploy; cannula.planner_names())")
            p.add_argument("--tolerance", type=_positive_mm, default=1.0,
                           help="target tolerance (mm, > 0; default 1)")
            p.add_argument("--iterations", type=_count(0), default=0,
                           help="planner iterations per task: > 0 plans deterministically, "
                                "bounded by iterations instead of --time (default 0: timed)")
            p.add_argument("--goal-attempts", type=_count(1), default=200,
                           help="IK goal queries per task with --iterations (>= 1)")
        else:
            p.add_argument("--robots", nargs="+", required=True,
                           help="robot files (YAML) to evaluate on the tasks")
            p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args(argv)
    try:
        if a.command == "plan":
            rows = plan_tasks(a.tasks, a.robot, a.mesh, mesh_unit=a.mesh_unit, time=a.time,
                              seed=a.seed, planner=a.planner, tolerance=a.tolerance * 1e-3,
                              iterations=a.iterations, goal_attempts=a.goal_attempts,
                              scheduler=a.scheduler, workers=a.workers, out_dir=a.out_dir,
                              progress=not a.quiet)
            solved = sum(r["status"] == "solved" for r in rows)
            print("%d of %d tasks solved; summary in %s" % (solved, len(rows),
                                                           os.path.join(a.out_dir, "summary.csv")))
            return 0 if solved == len(rows) else 12
        results = evaluate_robots(a.tasks, a.robots, a.mesh, mesh_unit=a.mesh_unit, seed=a.seed,
                                  scheduler=a.scheduler, workers=a.workers, progress=not a.quiet)
        if a.json:
            print(json.dumps(results))
        else:
            for r in results:
                print("%s: %d of %d tasks solved (score %.4f)" % (r["robot"], r["solved"],
                                                                 len(r["tasks"]), r["score"]))
        return 0
    except cannula.Error as e:
        print("cannula.distributed: %s" % e, file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
