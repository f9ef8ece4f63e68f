"""bench/report_plots.py's statistics and the paths its pages name."""
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))

import report_plots  # noqa: E402


def test_median_and_nearest_rank_p95():
    assert report_plots.median([3.0, 1.0, 2.0]) == 2.0
    assert report_plots.median([4.0, 1.0, 3.0, 2.0]) == 2.5
    # Nearest rank: the ceil(0.95 n)-th smallest value.
    v = [float(k) for k in range(1, 21)]  # 1..20: ceil(19) = 19th
    assert report_plots.p95(v) == 19.0
    assert report_plots.p95(v + [21.0]) == 20.0  # ceil(19.95) = 20th
    assert report_plots.p95([5.0]) == 5.0
    assert math.isnan(report_plots.p95([]))
    assert math.isnan(report_plots.median([None, float("nan")]))


def test_shown_paths_name_no_folder_of_the_machine(tmp_path):
    repo = tmp_path / "work" / "repo"
    page = report_plots.Report.__new__(report_plots.Report)
    page.out = str(repo / "docs")
    assert page.shown_path(str(repo / "build" / "report" / "e.md")) == os.path.join(
        "build", "report", "e.md")
    # Beside the repository (the shared data folder) as it is.
    assert page.shown_path(str(tmp_path / "work" / "shared" / "airways")) == os.path.join(
        os.pardir, "shared", "airways")
    # Further out (a scratch build folder): only its last two parts.
    assert page.shown_path("/scratch/b1/report/e.md") == os.path.join("...", "report", "e.md")
