#!/usr/bin/env python3
"""Planning from Python: the default example (the bronchial robot from fully retracted to a
target in a generation-2 bronchus of the shipped synthetic tree), exported and re-validated.

    PYTHONPATH=build/python python3 examples/python/plan_airway.py [OUT.json]

Units: SI (m, rad, s); the target in the scene's world frame (the mesh's).
"""
import os
import sys

import numpy as np

import cannula

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
out = sys.argv[1] if len(sys.argv) > 1 else "trajectory.json"
scene = cannula.load_scene(
    os.path.join(ROOT, "environments", "airways", "bronchial_tree_bronchial.yaml"))
target = np.array([-23.546, -4.941, 170.494]) * 1e-3

result = cannula.plan(scene, target=target, time=1.0, seed=1)
print("plan:", result.status, "in %.3f s" % result.times["total"])
if not result.solved:
    print("why:", result.failure["reason"], "-", result.failure["explanation"])
    sys.exit(1)
traj = result.trajectory()
w = traj.waypoints
print("%d waypoints over %.2f s, min clearance %.3f mm, min margin %.3f"
      % (len(w["time"]), traj.duration, traj.min_clearance * 1e3, traj.min_margin))
print("final tip", np.round(w["tip_position"][-1] * 1e3, 3), "mm")
traj.write_json(out)
check = cannula.validate(scene, out)
print("wrote", out, "- validate:", check.status)
sys.exit(0 if check.valid else 1)
