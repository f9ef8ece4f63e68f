"""Shared fixtures of the Python tests: the repository, the command-line tool (to compare the
bindings with its JSON) and the shipped robots and scenes.

Run from the build: ctest -R python_tests, or
    PYTHONPATH=build/python CANNULA_CLI=build/cannula python3 -m pytest python/tests
"""
import json
import os
import subprocess

import pytest

import cannula

# Child interpreters (examples, README blocks, Dask workers) import the same module, whatever
# their working directory.
os.environ["PYTHONPATH"] = os.pathsep.join(
    [os.path.dirname(os.path.dirname(os.path.abspath(cannula.__file__)))]
    + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])

SOURCE = os.environ.get(
    "CANNULA_SOURCE_DIR", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
)
CLI = os.environ.get("CANNULA_CLI", os.path.join(SOURCE, "build", "cannula"))


def path(*parts):
    return os.path.join(SOURCE, *parts)


def run_cli(*args, expect=(0,)):
    """Runs the command-line tool with --json; returns (exit code, parsed stdout)."""
    p = subprocess.run([CLI, *args, "--json"], capture_output=True, text=True, timeout=600)
    assert p.returncode in expect, (args, p.returncode, p.stderr)
    return p.returncode, json.loads(p.stdout)


@pytest.fixture(scope="session")
def cli():
    if not os.path.isfile(CLI):
        pytest.skip("the command-line tool is not built (set CANNULA_CLI)")
    return run_cli


@pytest.fixture(scope="session")
def three_tube():
    import cannula

    return cannula.load_robot(path("environments", "robots", "three_tube.yaml"))


@pytest.fixture(scope="session")
def bronchial_scene():
    import cannula

    return cannula.load_scene(path("environments", "airways", "bronchial_tree_bronchial.yaml"))


# The default example's target (mm, world frame): the first task of bronchial_tree_tasks.json.
EXAMPLE_TARGET_MM = (-23.546, -4.941, 170.494)
