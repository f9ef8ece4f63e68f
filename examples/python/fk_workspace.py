#!/usr/bin/env python3
"""Forward kinematics from Python: one configuration, then the reachable workspace of the
three-tube robot as a scatter plot (matplotlib), coloured by stability margin.

    PYTHONPATH=build/python python3 examples/python/fk_workspace.py [OUT.png] [--samples N]

Units: SI (m, rad); positions in the robot's base frame (z along the base axis).
"""
import argparse
import os

import numpy as np

import cannula

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")

ap = argparse.ArgumentParser()
ap.add_argument("out", nargs="?", default="workspace.png")
ap.add_argument("--samples", type=int, default=20000)
a = ap.parse_args()

robot = cannula.load_robot(os.path.join(ROOT, "environments", "robots", "three_tube.yaml"))
t, r = robot.mid_configuration()
fk = robot.forward_kinematics(translation=t, rotation=r + [0.0, 0.5, -0.5])
print("tip at", np.round(fk.tip_position * 1e3, 3), "mm, psi", np.round(fk.psi, 4),
      "rad, stability margin", round(fk.stability_margin, 4))
print("backbone: %d points 1 mm apart" % len(fk.backbone(spacing=1e-3)))

# Random configurations inside the joint limits: each tube's distal end beyond the one around it.
rng = np.random.default_rng(1)
lengths = robot.tube_lengths
n = robot.tube_count
ends = np.sort(rng.uniform(0.0, 0.9, (a.samples, n)) * lengths.min(), axis=1)
translations = ends - lengths
rotations = rng.uniform(-np.pi, np.pi, (a.samples, n))
batch = robot.forward_kinematics_batch(translations, rotations)
ok = batch["ok"]
print("%d of %d configurations inside the limits and converged" % (ok.sum(), a.samples))

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed (apt-get install python3-matplotlib): no plot")
else:
    tips = batch["tip_positions"][ok] * 1e3
    fig, ax = plt.subplots(figsize=(6, 5))
    sc = ax.scatter(tips[:, 0], tips[:, 2], c=batch["stability_margin"][ok], s=1, cmap="viridis")
    fig.colorbar(sc, label="stability margin")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm, along the base axis)")
    ax.set_title("%s: tip positions of %d configurations" % (robot.name, ok.sum()))
    ax.set_aspect("equal")
    fig.savefig(a.out, dpi=120, bbox_inches="tight")
    print("wrote", a.out)
