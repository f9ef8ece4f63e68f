#!/usr/bin/env python3
"""Inverse kinematics from Python: a tip target made by the forward kinematics, solved back;
then a target out of reach, which comes back as a status with the closest configuration.

    PYTHONPATH=build/python python3 examples/python/ik.py

Units: SI (m, rad); targets in the robot's base frame.
"""
import os

import numpy as np

import cannula

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
robot = cannula.load_robot(os.path.join(ROOT, "environments", "robots", "three_tube.yaml"))

t, r = robot.mid_configuration()
target = robot.forward_kinematics(t + [0.0, 0.01, 0.02], r + [0.0, 0.8, -0.4]).tip_position
# A restart budget instead of a wall-clock one: the same answer on any machine.
solver = cannula.IkSolver(robot, tolerance=1e-6, time_budget=float("inf"), max_restarts=100)
ik = solver.solve(target=target)
print("target", np.round(target * 1e3, 3), "mm:", ik.status,
      "error %.3g mm after %d restarts" % (ik.position_error * 1e3, ik.restarts))
print("  translation (mm)", np.round(ik.translation * 1e3, 3), "rotation (deg)",
      np.round(np.degrees(ik.rotation), 2))
far = solver.solve(target=[0.0, 0.0, 1.0])
print("target 1 m away:", far.status, "closest tip %.1f mm off" % (far.position_error * 1e3))
