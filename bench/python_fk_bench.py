#!/usr/bin/env python3
"""Cost of Robot.forward_kinematics_batch per configuration against the C++ loop it runs.

    PYTHONPATH=build/python python3 bench/python_fk_bench.py [--count 20000] [--repeats 7]

For each shipped robot, the same N random configurations inside the joint limits (each tube's
distal end beyond the one around it) are solved (a) by forward_kinematics_batch from numpy
arrays to numpy arrays and (b) by the bare C++ loop over the already converted configurations
(Robot._fk_loop_seconds: forwardKinematics from the untwisted guess, as the batch does, timed in
C++), alternately, `repeats` times; the table gives the medians per configuration and their
ratio (the issue's target: within 1.3x), and (c) N single forward_kinematics calls from Python.
"""
import argparse
import os
import statistics
import time

import numpy as np

import cannula

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def configurations(robot, count, seed=1):
    rng = np.random.default_rng(seed)
    lengths = robot.tube_lengths
    ends = np.sort(rng.uniform(0.0, 0.9, (count, robot.tube_count)) * lengths.min(), axis=1)
    return ends - lengths, rng.uniform(-np.pi, np.pi, (count, robot.tube_count))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    print("| robot | torsion | N | batch (us/config) | C++ loop (us/config) | ratio | single calls (us/call) |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for name in ("seed_prototype", "three_tube", "bronchial", "seed_prototype_cosserat"):
        robot = cannula.load_robot(os.path.join(ROOT, "environments", "robots", name + ".yaml"))
        count = a.count if robot.torsion != "cosserat" else max(1, a.count // 20)
        T, R = configurations(robot, count)
        batch, loop = [], []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            robot.forward_kinematics_batch(T, R)
            batch.append(time.perf_counter() - t0)
            loop.append(robot._fk_loop_seconds(T, R))
        singles = min(count, 2000)
        t0 = time.perf_counter()
        for k in range(singles):
            robot.forward_kinematics(T[k], R[k])
        single = (time.perf_counter() - t0) / singles
        b = statistics.median(batch) / count * 1e6
        c = statistics.median(loop) / count * 1e6
        print("| %s | %s | %d | %.3f | %.3f | %.3f | %.2f |"
              % (name, robot.torsion, count, b, c, b / c, single * 1e6))


if __name__ == "__main__":
    main()
