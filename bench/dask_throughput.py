#!/usr/bin/env python3
"""Throughput of a task file: the serial runner against cannula.distributed on Dask.

    PYTHONPATH=build/python python3 bench/dask_throughput.py TASKS.json ROBOT.yaml [--time 5]

Plans every task of TASKS.json (its `mesh`) with ROBOT.yaml four ways, seed 1: cannula.run_tasks
(what `cannula tasks` runs) on 1 and on 2 threads, and cannula.distributed.plan_tasks on a
LocalCluster of 1 and of 2 single-threaded worker processes (the cluster's start-up is not
timed; each worker loads the scene at its first task). Prints one Markdown table row per way:
runner, tasks, solved, wall time (s), tasks per minute.
"""
import argparse
import time

from dask.distributed import Client, LocalCluster

import cannula
from cannula import distributed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tasks")
    ap.add_argument("robot")
    ap.add_argument("--time", type=float, default=5.0, help="s per task")
    a = ap.parse_args()
    scene, tasks = cannula.task_file_scene(a.tasks, a.robot)
    rows = []

    def record(name, run):
        t0 = time.perf_counter()
        results = run()
        wall = time.perf_counter() - t0
        solved = sum(r["status"] == "solved" for r in results)
        rows.append((name, len(tasks), solved, wall, len(tasks) / wall * 60))

    for jobs in (1, 2):
        record("serial, %d thread%s" % (jobs, "s" if jobs > 1 else ""),
               lambda: cannula.run_tasks(scene, tasks, time=a.time, seed=1, jobs=jobs))
    for workers in (1, 2):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
        record("Dask, %d worker%s" % (workers, "s" if workers > 1 else ""),
               lambda: distributed.plan_tasks(a.tasks, a.robot, time=a.time, seed=1,
                                              client=client, progress=False))
        client.close()
        cluster.close()
    print("| runner | tasks | solved | wall (s) | tasks / min |")
    print("|---|---:|---:|---:|---:|")
    for r in rows:
        print("| %s | %d | %d | %.1f | %.1f |" % r)


if __name__ == "__main__":
    main()
