"""The Python examples (examples/python/) run and do what they say, and every ```python block
of README.md runs as it stands (from the repository root, in a fresh interpreter)."""
import os
import re
import subprocess
import sys

import pytest

from conftest import SOURCE, path


def run(args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env,
                       timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    return p.stdout


def test_fk_workspace_example_plots_the_workspace(tmp_path):
    out = run([path("examples", "python", "fk_workspace.py"), str(tmp_path / "w.png"),
               "--samples", "2000"], tmp_path)
    assert "configurations inside the limits" in out
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    png = (tmp_path / "w.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10000


def test_ik_example_converges_and_reports_the_far_target(tmp_path):
    out = run([path("examples", "python", "ik.py")], tmp_path)
    assert ": converged" in out and "not_converged" in out


def test_plan_example_writes_a_valid_trajectory(tmp_path):
    out = run([path("examples", "python", "plan_airway.py"), str(tmp_path / "t.json")], tmp_path)
    assert "validate: valid" in out
    assert (tmp_path / "t.json").stat().st_size > 1000


def python_blocks():
    text = open(os.path.join(SOURCE, "README.md")).read()
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_readme_has_python_snippets():
    assert len(python_blocks()) >= 2


@pytest.mark.parametrize("index", range(len(python_blocks())))
def test_readme_python_snippet_runs(index, tmp_path):
    code = python_blocks()[index]
    script = tmp_path / ("readme_%d.py" % index)
    script.write_text(code)
    env = dict(os.environ, MPLBACKEND="Agg", CANNULA_README_OUT=str(tmp_path))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=SOURCE,
                       env=env, timeout=600)
    assert p.returncode == 0, "README python block %d:\n%s\n%s" % (index, p.stdout, p.stderr)
