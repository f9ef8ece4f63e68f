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


def test_the_design_space_is_read_from_the_designs(tmp_path):
    """The space the designs searched (`cannula design --json`'s `space`): the built-in default or a
    file, its name and its curved tubes, as the report's design row and evidence name them."""
    design = tmp_path / "real" / "design"
    design.mkdir(parents=True)
    page = report_plots.Report.__new__(report_plots.Report)
    page.work = str(tmp_path)
    assert page.design_space() is None and page.space_text() == ""
    page._designs = None
    (design / "patient1.design.json").write_text(
        '{"space": "environments/design/bronchoscope_3tube.yaml (built in)"}')
    s = page.design_space()
    assert (s["name"], s["curved"], s["sheath_curved"]) == ("bronchoscope-3tube", 3, True)
    assert page.space_text() == ", design space `environments/design/bronchoscope_3tube.yaml`"
    four = os.path.join(ROOT, "environments", "design", "bronchoscope_4tube.yaml")
    (design / "patient1.design.json").write_text('{"space": "%s"}' % four)
    page._designs = None  # read once per report: a new report reads the new file
    s = page.design_space()
    assert (s["name"], s["curved"], s["sheath_curved"]) == ("bronchoscope-4tube", 3, False)
    assert page.space_text() == ", design space `environments/design/bronchoscope_4tube.yaml`"


def test_report_refuses_a_missing_design_space_before_writing_anything(tmp_path):
    import subprocess
    out = tmp_path / "docs"
    out.mkdir()
    (out / "benchmarks.md").write_text("# page\n")
    r = subprocess.run([os.path.join(ROOT, "bench", "report"), "--only", "real-airways",
                        "--no-build", "--build-dir", str(tmp_path / "build"), "--out", str(out),
                        "--design-space", str(tmp_path / "no-folder" / "missing.yaml"), "--designs"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "--design-space: no such file" in r.stderr and "missing.yaml" in r.stderr
    assert sorted(os.listdir(out)) == ["benchmarks.md"]
    assert (out / "benchmarks.md").read_text() == "# page\n"


def test_report_only_refuses_a_folder_without_a_page_at_once(tmp_path):
    """--only splices its section into an existing benchmarks.md: without one, bench/report says
    so before running anything (it used to fail only at the end, after the runs)."""
    import subprocess
    out = tmp_path / "docs"
    r = subprocess.run([os.path.join(ROOT, "bench", "report"), "--only", "real-airways",
                        "--no-build", "--build-dir", str(tmp_path / "build"), "--out", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "--only needs an existing" in r.stderr and "benchmarks.md" in r.stderr
    assert not out.exists()


def test_wilson_interval_bounds_are_the_rates_k_over_n_lies_z_standard_errors_from():
    z = 1.959964
    for k, n in ((13, 32), (1, 8), (50, 75), (7, 40)):
        lo, hi = report_plots.wilson(k, n)
        p = k / n
        assert lo < p < hi
        for p0 in (lo, hi):  # (p - p0)^2 = z^2 p0 (1 - p0) / n at both ends
            assert math.isclose((p - p0) ** 2, z * z * p0 * (1 - p0) / n, rel_tol=1e-9)
    # No success: from 0 to z^2 / (n + z^2); all successes: the mirror image.
    lo, hi = report_plots.wilson(0, 32)
    assert lo == 0.0 and math.isclose(hi, z * z / (32 + z * z))
    lo, hi = report_plots.wilson(32, 32)
    assert math.isclose(lo, 32 / (32 + z * z)) and hi == 1.0
    assert all(math.isnan(v) for v in report_plots.wilson(0, 0))
    assert report_plots.share(13, 32) == "13 / 32 (41 %, 95 % interval 26-58 %)"


def test_real_airway_rates_carry_their_interval_in_the_table_and_the_headline(tmp_path):
    """A real-airways section rendered from a work folder of 2 patients (3 of 8 tasks solved):
    the 'all' column and the headline row give the rate with the Wilson interval of 3 in 8."""
    airways = tmp_path / "airways"
    work = tmp_path / "work"
    (work / "real" / "shipped").mkdir(parents=True)
    (work / "machine.txt").write_text("airways=%s\ndate=2026-12-24\n" % airways)
    for pat, solved in (("patient1", 2), ("patient2", 1)):
        (airways / "medmpd" / pat).mkdir(parents=True)
        (airways / "medmpd" / pat / "tasks.json").write_text('{"tasks": []}')
        d = work / "real" / "shipped" / pat
        d.mkdir()
        rows = ["id,status,reason,plan_time_s,goal_states"]
        for i in range(4):
            ok = i < solved
            rows.append("%s_t%d,%s,%s,0.5,%d" % (pat, i, "solved" if ok else "unsolved",
                                                 "" if ok else "goals_touch_wall", 1 if ok else 0))
        (d / "summary.csv").write_text("\n".join(rows) + "\n")
    page = report_plots.Report(str(work), str(tmp_path / "out"), plots=False)
    page.real_airways()
    lo, hi = report_plots.wilson(3, 8)
    interval = "95 %% interval %.0f-%.0f %%" % (100 * lo, 100 * hi)
    assert "| 3 / 8 (38 %%, %s) |" % interval in "\n".join(page.md)
    assert page.headline == [["Real airways (bronchial (shipped), 8 Med-MPD tasks, 5 s)",
                              "3 of 8 tasks solved (38 %%; %s)" % interval]]
