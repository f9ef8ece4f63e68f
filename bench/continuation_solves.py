#!/usr/bin/env python3
"""The continuation's work: equilibrium solves of followPath, counted (deterministic, so two
builds compare exactly, whatever the machine's load).

    PYTHONPATH=build/python python3 bench/continuation_solves.py

For each shipped transmission-model robot, 150 random straight turning motions (each tube's
distal end drawn beyond the one around it, rotations uniform in [-pi, pi] at both ends, the
start state turned from rest, 20 samples): the solves and snaps summed. Then two sweeps of the
seed prototype: the shallow fold at lambda = 1.0006 (translations -93.5, -155.9 mm, the tube
turned to 230 degrees) and the full overlap (the wire turned a full turn), 100 samples each.
"""
import math

import numpy as np

import cannula
from os.path import abspath, dirname, join

ROBOTS = join(dirname(abspath(__file__)), "..", "environments", "robots")


def main():
    for name in ("bronchial.yaml", "seed_prototype.yaml", "three_tube.yaml"):
        r = cannula.load_robot(join(ROBOTS, name))
        rng = np.random.default_rng(7)
        lengths = r.tube_lengths
        solves = snaps = k = 0
        while k < 150:
            t0 = -lengths + np.sort(rng.uniform(0.05, 1.0, r.tube_count)) * lengths
            a0 = rng.uniform(-math.pi, math.pi, r.tube_count)
            a1 = rng.uniform(-math.pi, math.pi, r.tube_count)
            if not (r.check_limits(t0, a0)[0] and r.check_limits(t0, a1)[0]):
                continue
            rest = r.turn_from_rest(t0, a0)
            if rest["status"] != "completed":
                continue
            p = r.follow_path((t0, a0), (t0, a1), psi0=rest["final_psi"], samples=20)
            solves += p["solves"]
            snaps += len(p["snaps"])
            k += 1
        print("%s: %d motions, %d solves, %d snaps" % (name, k, solves, snaps))
    seed = cannula.load_robot(join(ROBOTS, "seed_prototype.yaml"))
    for what, t, end in (("lambda 1.0006, tube to 230 deg", [-93.5e-3, -155.9e-3],
                          [math.radians(230), 0.0]),
                         ("full overlap, wire a full turn", [-93.5e-3, -208.5e-3],
                          [0.0, -2.0 * math.pi])):
        t = np.array(t)
        p = seed.follow_path((t, np.zeros(2)), (t, np.array(end)), samples=100)
        print("seed, %s, 100 samples: %d solves, %d snaps" % (what, p["solves"], len(p["snaps"])))


if __name__ == "__main__":
    main()
