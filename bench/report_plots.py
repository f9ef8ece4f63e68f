#!/usr/bin/python3
"""Tables and plots of bench/report: reads the CSV / JSON the benchmarks wrote in WORK, writes
OUT/benchmarks.md and OUT/*.png (matplotlib, Debian's python3-matplotlib), and replaces the
headline table of README.md between its bench-report markers.

    /usr/bin/python3 bench/report_plots.py WORK OUT [--plots 0|1] [--readme README.md]
"""
import argparse
import csv
import json
import math
import os
import shutil
import statistics
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository root

BEGIN = "<!-- bench-report:begin -->"
END = "<!-- bench-report:end -->"


def read_csv(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        lines = [l for l in f if not l.startswith("#")]
    return list(csv.DictReader(lines))


def fnum(x):
    try:
        v = float(x)
    except (TypeError, ValueError):
        return float("nan")
    return v


def g(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if v == 0:
        return "0"
    if abs(v) >= 1e4 or abs(v) < 1e-3:
        return "%.1e" % v
    return ("%." + str(digits) + "g") % v


def median(v):
    v = sorted(x for x in v if x is not None and not math.isnan(x))
    if not v:
        return float("nan")
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def p95(v):
    """The 95th percentile by nearest rank (the smallest value with at least 95 % of the values
    at or below it); NaN for no values."""
    v = sorted(x for x in v if x is not None and not math.isnan(x))
    return v[max(0, math.ceil(0.95 * len(v)) - 1)] if v else float("nan")


def wilson(k, n, z=1.959964):
    """The Wilson score interval (default 95 %) of a success rate of k in n: the rates p0 for which
    k / n lies within z standard errors sqrt(p0 (1 - p0) / n) of p0. How far a rate measured on n
    tasks may lie from the rate on many more tasks of the same kind, taking the n tasks as a random
    sample of them (the design, the search's and the planner's seeds fixed). (nan, nan) for
    n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def interval(k, n):
    """'95 % interval a-b %': the Wilson interval of k in n, in percent."""
    lo, hi = wilson(k, n)
    return "95 %% interval %.0f-%.0f %%" % (100.0 * lo, 100.0 * hi)


def share(k, n):
    """'k / n (r %, 95 % interval a-b %)': a success rate with its Wilson interval."""
    return "%d / %d (%.0f %%, %s)" % (k, n, 100.0 * k / n, interval(k, n))


def path_deviation(centreline, task):
    """The largest distance (mm) of a task's centreline path (`path_node_ids`) from the straight
    segment between its base origin and its target; None without the path."""
    ids = task.get("path_node_ids")
    if not centreline or not ids or "base_pose" not in task or "target" not in task:
        return None
    a = [row[3] for row in task["base_pose"][:3]]
    b = task["target"]
    ab = [q - p for p, q in zip(a, b)]
    ll = sum(x * x for x in ab)
    worst = 0.0
    for k in ids:
        p = centreline["nodes"][k]["xyz"]
        ap = [q - r for r, q in zip(a, p)]
        t = 0.0 if ll == 0 else max(0.0, min(1.0, sum(x * y for x, y in zip(ap, ab)) / ll))
        worst = max(worst, math.sqrt(sum((ap[i] - t * ab[i]) ** 2 for i in range(3))))
    return worst


def table(header, rows, align=None):
    align = align or ["---"] + ["---:"] * (len(header) - 1)
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(align) + "|"]
    for r in rows:
        out.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(out)


class Report:
    def __init__(self, work, out, plots, section=None, evidence=None):
        self.work, self.out, self.plots = work, out, plots
        self.section, self.evidence = section, evidence
        self.machine = {}
        with open(os.path.join(work, "machine.txt")) as f:
            for line in f:
                k, _, v = line.rstrip("\n").partition("=")
                self.machine[k] = v
        self.md = []
        self.headline = []
        self.figures = []
        if plots:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            self.plt = plt
            plt.rcParams.update({"font.size": 8, "figure.dpi": 90, "savefig.dpi": 90})

    def save(self, fig, name, caption):
        path = os.path.join(self.out, name)
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        self.plt.close(fig)
        self.md.append("![%s](%s)\n\n*%s*\n" % (caption, name, caption))
        self.figures.append(name)

    # --- FK ------------------------------------------------------------------------------------
    def bench_fk(self):
        path = os.path.join(self.work, "bench_fk.json")
        self.gb = {}
        if os.path.exists(path):
            data = json.load(open(path))
            for b in data.get("benchmarks", []):
                if b.get("aggregate_name") == "median":
                    self.gb[b["run_name"]] = b
        return self.gb

    def gb_ns(self, name):
        b = self.gb.get(name)
        if not b:
            return float("nan")
        scale = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[b.get("time_unit", "ns")]
        return b["real_time"] * scale

    def fk(self):
        self.bench_fk()
        wp = read_csv(os.path.join(self.work, "work_precision.csv"))
        self.md.append("## Forward kinematics\n")
        self.md.append(
            "`bench_fk` (Google Benchmark, median of the repetitions): one `forwardKinematics` call "
            "(limit check, links, equilibrium, stability margin, shape) along a closed path of "
            "about 4400 nearby configurations; warm = each call starts from the previous answer, "
            "cold = from psi = alpha; rigid = the torsionless model. ns per call.\n")
        rows = []
        for torsion in ("transmission", "rigid"):
            for start in ("warm", "cold"):
                row = ["%s, %s" % (torsion, start)]
                for robot in ("seed_prototype", "three_tube"):
                    name = "fk/%s/%s/%s" % (robot, torsion, start)
                    b = self.gb.get(name, {})
                    it = b.get("newton_iters")
                    row.append(g(self.gb_ns(name), 4) + ("" if it is None or torsion == "rigid"
                                                         else " (%.2f it.)" % it))
                rows.append(row)
        self.md.append(table(["benchmark", "seed_prototype", "three_tube"], rows))
        self.md.append(
            "\n`work_precision`: M configurations along a random path (steps <= 0.5 mm and 1 deg), "
            "against a reference chain solved to 1e-15; each method warm-starts from its own "
            "previous answer. *psi err*: max over tubes of |psi - psi_ref| (rad), max and median "
            "over the chain; *tip err*: largest tip position error (m). Times: median of the "
            "repetitions, ns per call (equilibrium = q -> psi; FK = q -> tip).\n")
        rows = []
        for r in wp:
            label = {"newton": "Newton, tol %s" % r["setting"], "seed_taylor": "seed Taylor (5th order)",
                     "torsionless": "torsionless (psi = alpha)"}.get(r["method"], r["method"])
            rows.append([r["robot"], label, g(fnum(r["time_equilibrium_ns"]), 4),
                         g(fnum(r["time_fk_ns"]), 4), g(fnum(r["psi_err_max_rad"])),
                         g(fnum(r["psi_err_median_rad"])), g(fnum(r["tip_err_max_m"]))])
        self.md.append(table(["robot", "method", "equilibrium (ns)", "FK (ns)", "psi err max (rad)",
                              "psi err median (rad)", "tip err max (m)"], rows,
                             ["---", "---"] + ["---:"] * 5))
        self.md.append("")
        if self.plots and wp:
            plt = self.plt
            fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
            floor = 1e-17
            for ax, robot in zip(axes, ("seed_prototype", "three_tube")):
                rs = [r for r in wp if r["robot"] == robot]
                newton = [r for r in rs if r["method"] == "newton"]
                for key, style, lab in (("psi_err_max_rad", "o-", "Newton, psi err max (rad)"),
                                        ("tip_err_max_m", "s--", "Newton, tip err max (m)")):
                    xs = [max(fnum(r[key]), floor) for r in newton]
                    ys = [fnum(r["time_fk_ns"]) for r in newton]
                    ax.plot(xs, ys, style, label=lab, ms=4)
                    for r, x, y in zip(newton, xs, ys):
                        if key == "psi_err_max_rad":
                            ax.annotate(r["setting"], (x, y), fontsize=6, xytext=(2, 3),
                                        textcoords="offset points")
                for method, marker, lab in (("seed_taylor", "^", "seed Taylor"),
                                            ("torsionless", "x", "torsionless")):
                    for r in rs:
                        if r["method"] == method:
                            ax.plot([max(fnum(r["psi_err_max_rad"]), floor)], [fnum(r["time_fk_ns"])],
                                    marker, ms=7, label=lab + " (psi err)")
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.set_xlabel("error (max over the chain; 0 drawn at 1e-17)")
                ax.set_ylabel("FK time per call (ns)")
                ax.set_title(robot)
                ax.grid(True, which="both", alpha=0.3)
            for ax in axes:
                ax.legend(fontsize=6)
            self.save(fig, "fk_work_precision.png",
                      "FK work-precision: error against time per call, Newton at tolerances "
                      "1e-2..1e-12 (labels), the seed's Taylor method and the torsionless model")
        default = {r["robot"]: r for r in wp if r["method"] == "newton" and r["setting"] == "1e-10"}
        t = default.get("three_tube")
        self.headline.append([
            "FK (3-tube, transmission torsion, warm)",
            "%s ns per call; psi error of the default solver %s rad (max over %s)" % (
                g(self.gb_ns("fk/three_tube/transmission/warm"), 4),
                g(fnum(t["psi_err_max_rad"])) if t else "n/a", "the chain")])

    # --- Jacobians -----------------------------------------------------------------------------
    def jacobian(self):
        jc = read_csv(os.path.join(self.work, "jacobian.csv"))
        self.md.append("## Jacobians\n")
        self.md.append(
            "Timings from `bench_fk` (`jacobian/<robot>/analytic`: `tipJacobian` at the warm "
            "equilibria of the FK path; `finite_differences`: central differences, steps 1e-6, "
            "each perturbed equilibrium solved to 1e-14), ns per call:\n")
        rows = []
        for robot in ("seed_prototype", "three_tube"):
            fk = self.gb_ns("fk/%s/transmission/warm" % robot)
            an = self.gb_ns("jacobian/%s/analytic" % robot)
            fd = self.gb_ns("jacobian/%s/finite_differences" % robot)
            rows.append([robot, g(fk, 4), g(an, 4), g(an / fk if fk else float("nan")), g(fd, 4)])
        self.md.append(table(["robot", "FK warm (ns)", "analytic (ns)", "analytic in FK calls",
                              "finite differences (ns)"], rows))
        self.md.append(
            "\nWork-precision (`work_precision --jacobian-csv`): at 500 configurations of each "
            "robot's path, the relative error max |J - J_ref| / max |J_ref| against a Richardson "
            "extrapolation of central differences at 1e-5 and 5e-6 (floor about 1e-11); median, "
            "95th percentile and max over the configurations. The few large maxima (also for the "
            "analytic Jacobian) are configurations where the reference is wrong, not the method: "
            "a step of the reference crosses a section boundary (FK is only piecewise smooth in "
            "the translations) or comes close to a snap. Time per call includes one FK at the "
            "stored equilibrium (`fk_only`: that FK alone).\n")
        rows = [[r["robot"], r["method"], r["step"], g(fnum(r["time_ns"]), 4), g(fnum(r["err_median"])),
                 g(fnum(r.get("err_p95"))), g(fnum(r["err_max"])), r["configs"]] for r in jc]
        self.md.append(table(["robot", "method", "step", "time (ns)", "error median", "error p95",
                              "error max", "configs"], rows, ["---", "---", "---"] + ["---:"] * 5))
        self.md.append("")
        if self.plots and jc:
            plt = self.plt
            fig, ax = plt.subplots(figsize=(5.5, 3.4))
            for robot, color in (("seed_prototype", "C0"), ("three_tube", "C1")):
                fd = [r for r in jc if r["robot"] == robot and r["method"] == "finite_differences"]
                ax.plot([max(fnum(r["err_median"]), 1e-17) for r in fd], [fnum(r["time_ns"]) for r in fd],
                        "o-", color=color, label="%s, finite differences" % robot, ms=4)
                for r in fd:
                    ax.annotate("h=" + r["step"], (max(fnum(r["err_median"]), 1e-17), fnum(r["time_ns"])),
                                fontsize=6, xytext=(2, 3), textcoords="offset points")
                for r in jc:
                    if r["robot"] == robot and r["method"] == "analytic":
                        ax.plot([max(fnum(r["err_median"]), 1e-17)], [fnum(r["time_ns"])], "*",
                                color=color, ms=11, label="%s, analytic" % robot)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("relative error of J (median over 500 configurations)")
            ax.set_ylabel("time per call (ns, with one FK)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=6)
            self.save(fig, "jacobian_work_precision.png",
                      "Jacobian work-precision: analytic against central finite differences at "
                      "steps 1e-3..1e-8")
        an = [r for r in jc if r["robot"] == "three_tube" and r["method"] == "analytic"]
        fk = self.gb_ns("fk/three_tube/transmission/warm")
        aj = self.gb_ns("jacobian/three_tube/analytic")
        self.headline.append([
            "Jacobian (3-tube, analytic)",
            "%s ns (%s FK calls; finite differences %s ns); error %s against the reference" % (
                g(aj, 4), g(aj / fk if fk else float("nan")),
                g(self.gb_ns("jacobian/three_tube/finite_differences"), 4),
                g(fnum(an[0]["err_median"])) if an else "n/a")])

    # --- Cosserat ------------------------------------------------------------------------------
    def cosserat(self):
        rows = read_csv(os.path.join(self.work, "cosserat.csv"))
        diff = read_csv(os.path.join(self.work, "cosserat_diff.csv"))
        self.md.append("## Cosserat model\n")
        self.md.append(
            "`cosserat_bench`: each shipped robot loaded with `torsion: cosserat`, configurations "
            "along a random 1 kHz-like path (rotations within +-180 deg); a reference chain at 640 "
            "steps per radian with steps of at most 0.5 mm, Newton tolerance 1e-14; then for each "
            "setting (`steps_per_radian`, `max_step`) the chain timed with "
            "`forwardKinematics` warm-started from its own previous answer (a complete FK call: "
            "limits, shooting, margin, shape; median of the repetitions) and its tip compared "
            "with the reference. The default setting is 15 steps per radian, steps of at most "
            "10 mm. Jacobian: `tipJacobian` (analytic, "
            "propagated sensitivities) at the default setting, mean per call.\n")
        self.md.append(table(["robot", "steps/rad", "max step (mm)", "FK (ns)", "Jacobian (ns)",
                              "Jacobian in FK calls",
                              "tip error median (m)", "p95 (m)", "max (m)", "compared",
                              "other branch"],
                             [[r["robot"], r["steps_per_radian"], g(fnum(r["max_step_m"]) * 1e3),
                               g(fnum(r["fk_ns"]), 4),
                               g(fnum(r["jacobian_ns"]), 4),
                               g(fnum(r["jacobian_ns"]) / fnum(r["fk_ns"])),
                               g(fnum(r["err_median"])), g(fnum(r["err_p95"])), g(fnum(r["err_max"])),
                               r["compared"], r["other_branch"]] for r in rows],
                             ["---"] * 3 + ["---:"] * 8))
        if diff:
            self.md.append(
                "\nSeed model against Cosserat model over the same paths (tip distance where both "
                "are on the same branch; the seed model's torsionally rigid curved parts are the "
                "difference):\n")
            self.md.append(table(["robot", "median (mm)", "p95 (mm)", "max (mm)", "compared",
                                  "other branch"],
                                 [[r["robot"], g(fnum(r["diff_median"]) * 1e3), g(fnum(r["diff_p95"]) * 1e3),
                                   g(fnum(r["diff_max"]) * 1e3), r["compared"], r["other_branch"]]
                                  for r in diff], ["---"] + ["---:"] * 5))
        self.md.append("")
        if self.plots and rows:
            plt = self.plt
            fig, ax = plt.subplots(figsize=(5.5, 3.4))
            for k, robot in enumerate(sorted({r["robot"] for r in rows})):
                rr = [r for r in rows if r["robot"] == robot and fnum(r["max_step_m"]) >= 1.0]
                ax.plot([max(fnum(r["err_max"]), 1e-14) for r in rr], [fnum(r["fk_ns"]) / 1e3 for r in rr],
                        "o-", color="C%d" % k, ms=4, label=robot)
                for r in rr:
                    ax.annotate(r["steps_per_radian"], (max(fnum(r["err_max"]), 1e-14), fnum(r["fk_ns"]) / 1e3),
                                fontsize=6, xytext=(2, 3), textcoords="offset points")
                d = [r for r in rows if r["robot"] == robot and fnum(r["max_step_m"]) < 1.0]
                ax.plot([max(fnum(r["err_max"]), 1e-14) for r in d], [fnum(r["fk_ns"]) / 1e3 for r in d],
                        "s--", color="C%d" % k, ms=3, mfc="none")
                for r in d:
                    ax.annotate("%g mm" % (fnum(r["max_step_m"]) * 1e3),
                                (max(fnum(r["err_max"]), 1e-14), fnum(r["fk_ns"]) / 1e3),
                                fontsize=5, xytext=(2, -7), textcoords="offset points")
            ax.axvline(1e-6, color="grey", lw=0.5)
            ax.axhline(20, color="grey", lw=0.5)
            ax.set_xscale("log")
            ax.set_xlabel("tip error, max over the path (m)")
            ax.set_ylabel("FK time (us, median)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=6)
            self.save(fig, "cosserat_work_precision.png",
                      "Cosserat FK work-precision against a tight reference: steps per radian "
                      "(circles, labels; steps unbounded) and max_step at 15 steps per radian "
                      "(squares); grey: the 1 um and 20 us targets")
        t = [r for r in rows if r["robot"] == "three_tube" and fnum(r["steps_per_radian"]) == 15.0
             and abs(fnum(r["max_step_m"]) - 0.01) < 1e-12]
        if t:
            t = t[0]
            self.headline.append([
                "Cosserat FK (3-tube, warm, default resolution)",
                "%s us per call, tip error max %s m; analytic Jacobian %s FK calls" % (
                    g(fnum(t["fk_ns"]) / 1e3), g(fnum(t["err_max"])),
                    g(fnum(t["jacobian_ns"]) / fnum(t["fk_ns"])))])

    # --- IK ------------------------------------------------------------------------------------
    def ik(self):
        rows = read_csv(os.path.join(self.work, "ik.csv"))
        self.md.append("## Inverse kinematics\n")
        self.md.append(
            "`ik_bench`: targets = tips of random configurations reached from the seed without a "
            "snap; one `IkSolver` per robot, 5 ms budget. Success: converged within the tolerance "
            "(at least 1e-5 m). The tolerance sweep uses the first 2000 targets.\n")
        self.md.append(table(["robot", "Jacobian", "tolerance (m)", "targets", "success (%)",
                              "median (us)", "p95 (us)", "median error (m)", "max error (m)"],
                             [[r["robot"], r["jacobian"], r["tolerance_m"], r["targets"],
                               r["success_percent"], g(fnum(r["median_us"])), g(fnum(r["p95_us"])),
                               g(fnum(r["median_error_m"])), g(fnum(r["max_error_m"]))] for r in rows],
                             ["---", "---", "---"] + ["---:"] * 6))
        self.md.append("")
        if self.plots and rows:
            plt = self.plt
            fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
            for robot, color in zip(sorted({r["robot"] for r in rows}), ("C0", "C1")):
                sweep = [r for r in rows if r["robot"] == robot and r["jacobian"] == "analytic"
                         and r["targets"] == min(x["targets"] for x in rows if x["robot"] == robot)]
                sweep.sort(key=lambda r: fnum(r["tolerance_m"]))
                axes[0].plot([fnum(r["median_error_m"]) for r in sweep], [fnum(r["median_us"]) for r in sweep],
                             "o-", color=color, label=robot + ", analytic", ms=4)
                for r in rows:
                    if r["robot"] == robot and r["jacobian"] != "analytic":
                        axes[0].plot([fnum(r["median_error_m"])], [fnum(r["median_us"])], "s",
                                     color=color, label=robot + ", finite differences")
                axes[1].plot([fnum(r["tolerance_m"]) for r in sweep], [fnum(r["success_percent"]) for r in sweep],
                             "o-", color=color, label=robot, ms=4)
            axes[0].set_xscale("log")
            axes[0].set_yscale("log")
            axes[0].set_xlabel("median position error (m)")
            axes[0].set_ylabel("median time per query (us)")
            axes[0].grid(True, which="both", alpha=0.3)
            axes[0].legend(fontsize=6)
            axes[1].set_xscale("log")
            axes[1].set_xlabel("tolerance (m)")
            axes[1].set_ylabel("success (%)")
            axes[1].grid(True, which="both", alpha=0.3)
            axes[1].legend(fontsize=6)
            self.save(fig, "ik_work_precision.png",
                      "IK: error against time over the tolerance sweep (1e-3..1e-9 m), and success")
        main = [r for r in rows if r["robot"].startswith("three_tube") and r["jacobian"] == "analytic"
                and r["tolerance_m"] == "1e-06"]
        if main:
            m = max(main, key=lambda r: int(r["targets"]))
            self.headline.append(["IK (3-tube, 1e-6 m, 5 ms budget)",
                                  "%s %% of %s targets; median %s us, p95 %s us" % (
                                      m["success_percent"], m["targets"], g(fnum(m["median_us"])),
                                      g(fnum(m["p95_us"])))])

    # --- collision -----------------------------------------------------------------------------
    def collision(self):
        rows = read_csv(os.path.join(self.work, "collision.csv"))
        self.md.append("## Collision\n")
        real = any(r["mesh"].startswith("patient") for r in rows)
        if not real:
            self.md.append(
                "**The real airways were absent** (%s): only the synthetic mesh was benchmarked. "
                "Pass `--airways DIR` (the folder holding `medmpd/patientN/`).\n" % (
                    "no airways folder given" if not self.machine.get("airways") else self.machine["airways"]))
        self.md.append(
            "`collision_bench`: the three-tube robot swept as capsules of at most the given length "
            "against each mesh; *max error* is the capsules' over-reach (sagitta, mm); times per "
            "call (us), median over the samples (`random`: random configurations, nearly all "
            "colliding; `free`: collision-free ones).\n")
        self.md.append(table(["mesh", "set", "triangles", "capsule (mm)", "max error (mm)",
                              "collides median (us)", "collides p95 (us)", "clearance median (us)",
                              "clearance p95 (us)"],
                             [[r["mesh"], r["set"], r["triangles"], r["capsule_length_mm"],
                               g(fnum(r["max_error_mm"])), g(fnum(r["collides_median_us"])),
                               g(fnum(r["collides_p95_us"])), g(fnum(r["clearance_median_us"])),
                               g(fnum(r["clearance_p95_us"]))] for r in rows],
                             ["---", "---"] + ["---:"] * 7))
        self.md.append("")
        if self.plots and rows:
            plt = self.plt
            fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharey=True)
            for ax, key, title in ((axes[0], "collides_median_us", "collides()"),
                                   (axes[1], "clearance_median_us", "clearance()")):
                for i, (mesh, sset) in enumerate(sorted({(r["mesh"], r["set"]) for r in rows})):
                    rs = sorted([r for r in rows if r["mesh"] == mesh and r["set"] == sset],
                                key=lambda r: fnum(r["max_error_mm"]))
                    label = ("synthetic tree" if mesh.startswith("synthetic") else mesh) + ", " + sset
                    ax.plot([fnum(r["max_error_mm"]) for r in rs], [fnum(r[key]) for r in rs],
                            "o-" if sset == "free" else "s--", ms=3, label=label)
                ax.set_xscale("log")
                ax.set_yscale("log")
                ax.set_xlabel("capsule error (mm)")
                ax.set_title(title)
                ax.grid(True, which="both", alpha=0.3)
            axes[0].set_ylabel("median time per call (us)")
            axes[1].legend(fontsize=5)
            self.save(fig, "collision_work_precision.png",
                      "Collision: geometric error (capsule over-reach) against time per call, "
                      "capsule lengths 0.5..8 mm")
        pick = [r for r in rows if r["capsule_length_mm"] in ("4", "4.0") and r["set"] == "free"]
        if pick:
            # Each column's worst mesh on its own: the slowest for collides need not be the
            # slowest for clearance.
            def worst(key):
                return max(pick, key=lambda r: fnum(r[key]))
            e, c, d = (worst(k) for k in ("max_error_mm", "collides_median_us",
                                           "clearance_median_us"))
            self.headline.append([
                "Collision (3-tube robot, 4 mm capsules, collision-free states)",
                "error up to %s mm (%s); collides %s us (%s), clearance %s us (%s) (medians, the "
                "slowest of %d meshes)" % (
                    g(fnum(e["max_error_mm"])), e["mesh"], g(fnum(c["collides_median_us"])),
                    c["mesh"], g(fnum(d["clearance_median_us"])), d["mesh"], len(pick))])

    # --- planning ------------------------------------------------------------------------------
    def planning(self):
        budgets = []
        for name in sorted(os.listdir(self.work)):
            if name.startswith("plan_") and os.path.isdir(os.path.join(self.work, name)) and name != "plan_full":
                try:
                    budgets.append((float(name[5:]), name))
                except ValueError:
                    pass
        budgets.sort()
        self.md.append("## Planning\n")
        self.md.append(
            "`plan_bench` on the 10 synthetic tasks (bronchial robot, shipped Weibel tree), "
            "OMPL's Benchmark at each time budget; success = an exact solution whose simplified "
            "path passes the final snap-free check. Times and path lengths over the successful "
            "runs (median); path length in the joint space's metric (m).\n")
        rows, data = [], {}
        for t, name in budgets:
            for r in read_csv(os.path.join(self.work, name, "plan_summary.csv")):
                data.setdefault(r["planner"], []).append((t, r))
                rows.append(["%g" % t, r["planner"], r["runs"], r["success_pct"], g(fnum(r["time_median_s"])),
                             g(fnum(r["time_p95_s"])), g(fnum(r["path_length_median_m"])),
                             g(fnum(r["min_clearance_median_mm"]))])
        self.md.append(table(["budget (s)", "planner", "runs", "success (%)", "time median (s)",
                              "time p95 (s)", "path length median (m)", "min clearance median (mm)"],
                             rows, ["---:", "---"] + ["---:"] * 6))
        full = read_csv(os.path.join(self.work, "plan_full", "plan_summary.csv"))
        if full:
            self.md.append("\nFull run (`plan_bench --tasks all --plan-check 20`):\n")
            self.md.append(table(list(full[0].keys()), [list(r.values()) for r in full]))
        self.md.append("")
        if self.plots and data:
            plt = self.plt
            fig, axes = plt.subplots(1, 3, figsize=(9, 3.0))
            markers = iter("osd^vx*")
            for planner, pts in sorted(data.items()):
                mk = next(markers)
                for ax, key in zip(axes, ("success_pct", "path_length_median_m", "min_clearance_median_mm")):
                    ax.plot([t for t, _ in pts], [fnum(r[key]) for _, r in pts], "-" + mk,
                            label=planner, ms=4, mfc="none")
            for ax, lab in zip(axes, ("success (%)", "path length median (m)",
                                      "min clearance median (mm)")):
                ax.set_xscale("log")
                ax.set_xlabel("time budget (s)")
                ax.set_ylabel(lab)
                ax.grid(True, which="both", alpha=0.3)
            axes[0].legend(fontsize=6)
            self.save(fig, "planning_budget.png",
                      "Planning: success rate and path quality against the time budget")
        rc = [r for t, r in data.get("rrtconnect", []) if t == 1.0]
        if rc:
            self.headline.append(["Planning (rrtconnect, synthetic tasks, 1 s)",
                                  "%s %% of %s runs; median solve %s s" % (
                                      rc[0]["success_pct"], rc[0]["runs"], g(fnum(rc[0]["time_median_s"])))])

    # --- real airways ---------------------------------------------------------------------------
    def real_airways(self):
        self.md.append("## Real airways\n")
        root = os.path.join(self.work, "real")
        airways = self.machine.get("airways")
        if not airways or not os.path.isdir(root):
            self.md.append("Skipped: the Med-MPD airways were absent when the report ran (see "
                           "`bench/report --help`, `--airways`).\n")
            return
        if self.section:
            self.md.append("Measured by `bench/report --only real-airways%s` on %s (same machine, "
                           "commit %s; the other sections are from the run named at the top).\n"
                           % (" --designs" if os.path.isdir(os.path.join(root, "design")) else "",
                              self.machine.get("date"), self.machine.get("commit")))
            if self.machine.get("rerun"):
                self.md.append("%s\n" % self.machine["rerun"])
        names = {"shipped": "bronchial (shipped)", "design": "design per patient"}
        labels = [(l, n) for l, n in names.items() if os.path.isdir(os.path.join(root, l))]
        # Other targets in the same lungs: "_heldout" anywhere in the tree, "_nearby" within 30 mm
        # of the task sites (bench/heldout_tasks.py --within 30).
        kinds = {"_heldout": "other sites and depths", "_nearby": "other sites within 30 mm and depths"}
        held = [(l + k, n) for k in kinds for l, n in labels if os.path.isdir(os.path.join(root, l + k))]

        def kind(label):
            return next((v for k, v in kinds.items() if label.endswith(k)), None)

        def shown(label, name):
            return name + (", " + kind(label) if kind(label) else "")
        patients = sorted(d for d in os.listdir(os.path.join(airways, "medmpd")) if d.startswith("patient"))
        task_of = {}  # task id -> the task (base depth, path, lumen fields), from the task files
        for pat in patients:
            files = [os.path.join(airways, "medmpd", pat, "tasks.json"),
                     os.path.join(root, "heldout_tasks", pat + ".json"),
                     os.path.join(root, "nearby_tasks", pat + ".json")]
            for path in files:
                try:
                    for t in json.load(open(path))["tasks"]:
                        task_of[t["id"]] = dict(t, patient=pat)
                except (OSError, ValueError, KeyError):
                    pass
        rows_of = {}
        for label, _ in labels + held:
            for pat in patients:
                rows_of[(label, pat)] = read_csv(os.path.join(root, label, pat, "summary.csv"))

        def solved(rs):
            return sum(1 for r in rs if r["status"] == "solved")

        def per_patient(labels_, what):
            header = ["robot"] + patients + ["all", "mean of the patients' shares"]
            rows = []
            for label, name in labels_:
                row, tot, n, shares = [shown(label, name)], 0, 0, []
                for pat in patients:
                    rs = rows_of[(label, pat)]
                    k = solved(rs)
                    row.append("%d / %d" % (k, len(rs)) if rs else "-")
                    tot, n = tot + k, n + len(rs)
                    if rs:
                        shares.append(k / len(rs))
                row.append(share(tot, n) if n else "-")
                row.append("%.0f %%" % (100.0 * sum(shares) / len(shares)) if shares else "-")
                rows.append(row)
            self.md.append(what)
            self.md.append(table(header, rows, ["---"] + ["---:"] * (len(header) - 1)))

        per_patient(labels,
                    "`cannula tasks` on the 75 Med-MPD tasks (5 patients x 5 start poses x 3 base "
                    "depths: 30, 60 and 90 mm of centreline between the base and the site), 5 s per "
                    "task, seed 1, every core; a task is solved when its plan passes the final "
                    "snap-free, collision-free check.%s\n"
                    % (" The design row is one `cannula design` per patient (%s s of search%s) on "
                       "that patient's 15 tasks%s." % (self.design_time(), self.space_text(),
                                                       self.secondary_text())
                       if any(l == "design" for l, _ in labels) else
                       " (`bench/report --designs` adds one design per patient.)"))
        levels = sorted({t.get("difficulty_level_mm") for t in task_of.values()
                         if t.get("difficulty_level_mm") is not None})
        if levels:
            self.md.append("\nSolved per base depth%s:\n" % (
                " (45 and 75 mm: the other sites and depths below)" if held else ""))
            rows = []
            for label, name in labels + held:
                row = [shown(label, name)]
                for lv in levels:
                    rs = [r for pat in patients for r in rows_of[(label, pat)]
                          if task_of.get(r["id"], {}).get("difficulty_level_mm") == lv]
                    row.append("%d / %d" % (solved(rs), len(rs)) if rs else "-")
                rows.append(row)
            self.md.append(table(["robot"] + ["%g mm" % lv for lv in levels], rows,
                                 ["---"] + ["---:"] * len(levels)))
        if held:
            per_patient([h for h in held if h[0].endswith("_heldout")] +
                        [h for h in held if h[0].endswith("_nearby")],
                        "\n**Other targets in the same lungs**: tasks at sites and base depths "
                        "that are not in the task file a design was made for "
                        "(`bench/heldout_tasks.py`: per patient 4 centreline sites at least 10 mm "
                        "from every task site and from each other, as deep in the tree as the "
                        "task sites, the target on the centreline; bases 45 and 75 mm of "
                        "centreline back, framed as the task files are), anywhere in the lungs "
                        "and, with `--within 30`, within 30 mm of a task site (the same region), "
                        "planned like the tasks above with each patient's design and with the "
                        "shipped robot:\n")
        # Every plan of the designs re-checked by `cannula validate`.
        checks = []
        for label, _ in labels + held:
            if not label.startswith("design"):
                continue
            for pat in patients:
                checks += read_csv(os.path.join(root, label, pat + ".validate.csv"))
        if checks:
            ok = sum(1 for c in checks if c.get("exit") == "0")
            self.md.append("\n`cannula validate` re-checked every plan of the designs (tasks and "
                           "other targets): **%d of %d pass**.\n" % (ok, len(checks)))
        self.md.append("\nWhy the unsolved tasks fail (the reasons `cannula tasks` reports) and the "
                       "planning times (s, medians; the solved tasks' time is the whole query):\n")
        rows = []
        for label, name in labels + held:
            rs = [r for pat in patients for r in rows_of[(label, pat)]]
            reasons = {}
            for r in rs:
                if r["status"] != "solved":
                    reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
            solved_t = sorted(fnum(r["plan_time_s"]) for r in rs if r["status"] == "solved")
            all_t = sorted(fnum(r["plan_time_s"]) for r in rs)
            rows.append([shown(label, name),
                         ", ".join("%s %d" % kv for kv in sorted(reasons.items(), key=lambda kv: -kv[1])) or "-",
                         g(median(solved_t)), g(solved_t[-1] if solved_t else float("nan")), g(median(all_t))])
        self.md.append(table(["robot", "unsolved: reason (tasks)", "solved: median time", "solved: max time",
                              "all tasks: median time"], rows, ["---", "---", "---:", "---:", "---:"]))
        # Planning where valid goal configurations exist (the goal search found at least one).
        rows = []
        for label, name in labels + held:
            rs = [r for pat in patients for r in rows_of[(label, pat)] if fnum(r.get("goal_states")) > 0]
            if not rs:
                continue
            k = solved(rs)
            t = sorted(fnum(r["plan_time_s"]) for r in rs if r["status"] == "solved")
            rows.append([shown(label, name),
                         "%d / %d (%.0f %%)" % (k, len(rs), 100.0 * k / len(rs)), g(median(t)),
                         g(p95(t))])
        if rows:
            self.md.append("\nWhere valid goal configurations exist (the tasks whose goal search found "
                           "at least one), solved within the 5 s and the time of the solved queries (s):\n")
            self.md.append(table(["robot", "solved", "median time", "p95 time"], rows,
                                 ["---", "---:", "---:", "---:"]))
        # Where goals exist but no path was found: where each goal's insertion-ordered deployment
        # fails (`failure.deployments` of `cannula tasks`' summary.jsonl).
        rows = []
        for label, name in labels + held:
            blocks, tasks = {}, 0
            for pat in patients:
                try:
                    lines = open(os.path.join(root, label, pat, "summary.jsonl")).read().splitlines()
                except OSError:
                    continue
                for line in lines:
                    f = json.loads(line).get("failure") or {}
                    if f.get("reason") != "no_path_in_time":
                        continue
                    tasks += 1
                    for d in f.get("deployments") or []:
                        # A wall touched or within the clearance: one row, as before the
                        # motion check told the two apart.
                        what = {"in_collision": "wall contact", "too_close": "wall contact",
                                "snap": "snap or branch change",
                                "branch_jump": "snap or branch change"}.get(d["status"], d["status"])
                        where = ("while %s extends" % d["extending_tube_name"]
                                 if d.get("extending_tube_name") else "while turning")
                        key = what if d["status"] == "valid" else "%s %s" % (what, where)
                        blocks[key] = blocks.get(key, 0) + 1
            if blocks:
                rows.append([shown(label, name), str(tasks), str(sum(blocks.values())),
                             ", ".join("%s %d" % kv for kv in sorted(blocks.items(), key=lambda kv: -kv[1]))])
        if rows:
            self.md.append("\nWhere goal configurations exist but no path was found in the 5 s "
                           "(`no_path_in_time`): where the insertion-ordered deployment of each goal "
                           "state (turn while retracted, then extend the tubes outermost first) first "
                           "fails (`failure.deployments`):\n")
            self.md.append(table(["robot", "tasks", "goal states", "first failure (goal states)"], rows,
                                 ["---", "---:", "---:", "---"]))
        self.md.append("")
        self.real_evidence(patients, task_of, rows_of)
        # The design search's progress, when `cannula design --json` recorded its history.
        hist = {}
        for pat, d in self.designs().items():
            h = d.get("history") or []
            if h:
                hist[pat] = h
        if self.plots and hist:
            plt = self.plt
            fig, ax = plt.subplots(figsize=(5, 3))
            for pat, h in sorted(hist.items()):
                ax.step([e.get("elapsed_s", i) for i, e in enumerate(h)],
                        [e.get("best_solved", e.get("best_score", float("nan"))) for e in h],
                        where="post", label=pat)
            ax.set_xlabel("search time (s)")
            ax.set_ylabel("tasks solved by the best design")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
            self.save(fig, "design_progress.png", "cannula design: the best design's tasks solved during the search")
        for label, name in labels + held:
            rs = [r for pat in patients for r in rows_of[(label, pat)]]
            if rs:
                k = solved(rs)
                what = ("%d Med-MPD tasks" % len(rs)) if not kind(label) else \
                    ("%d %s" % (len(rs), kind(label)))
                self.headline.append(["Real airways (%s, %s, 5 s)" % (name, what),
                                      "%d of %d tasks solved (%.0f %%; %s)"
                                      % (k, len(rs), 100.0 * k / len(rs), interval(k, len(rs)))])

    def secondary_text(self):
        """How the design searches used secondary tasks (`cannula design --secondary-tasks`)."""
        counts = [(d["score"].get("secondary_solved", 0), d["score"].get("secondary_tasks", 0))
                  for d in self.designs().values() if "score" in d]
        if not any(n for _, n in counts):
            return ""
        return (", ties broken by %d secondary tasks (`--secondary-tasks`, %s per patient, at "
                "further sites of the same lungs, none at a site of the other targets below: "
                "bench/report's `bench/heldout_tasks.py --exclude`), of which the designs solve %d"
                % (sum(n for _, n in counts), ", ".join(str(n) for _, n in counts),
                   sum(k for k, _ in counts)))

    def design_space(self):
        """The design space of the designs (`cannula design --json`'s `space`): its file, its name,
        the number of its tubes that may be curved and whether the sheath (the outermost tube) is one
        of them, read from the file (None where unknown)."""
        source = next((d["space"] for d in self.designs().values() if "space" in d), None)
        if source is None:
            return None
        default = os.path.join(REPO, "environments", "design", "bronchoscope_3tube.yaml")
        path = default if source.endswith("(built in)") else source
        try:
            text = open(path).read()
        except OSError:
            return {"path": path, "name": None, "curved": None, "text": None}
        import re
        name = re.search(r"^name:\s*(\S+)", text, re.M)
        flags = re.findall(r"^\s*curved:\s*(true|false)\b", text, re.M)  # outermost first
        return {"path": path, "name": name.group(1) if name else None,
                "curved": flags.count("true"), "sheath_curved": bool(flags) and flags[0] == "true",
                "text": text}

    def space_text(self):
        """", design space `FILE`" for the design row, the file named within the repository."""
        space = self.design_space()
        if not space:
            return ""
        path = os.path.relpath(space["path"], REPO) if space["path"].startswith(REPO + os.sep) else \
            os.path.basename(space["path"])
        return ", design space `%s`" % path

    def designs(self):
        """`cannula design --json` of each patient's design ({patient: object}, in patient order),
        read once: the design row, the evidence and the progress plot all use them."""
        if getattr(self, "_designs", None) is None:
            self._designs = {}
            d = os.path.join(self.work, "real", "design")
            for name in sorted(os.listdir(d)) if os.path.isdir(d) else []:
                if name.endswith(".design.json"):
                    try:
                        self._designs[name[:-len(".design.json")]] = json.load(open(os.path.join(d, name)))
                    except (OSError, ValueError):
                        pass
        return self._designs

    def design_time(self):
        return next((g(d["time_s"]) for d in self.designs().values() if "time_s" in d), "n/a")

    def real_evidence(self, patients, task_of, rows_of):
        """The evidence for the tasks no design solved: how far any design of the search got, the
        narrowest lumen along the task's centreline path against the thinnest catalogue tube plus
        the clearance, and how far that path strays from the straight line from the base to the
        target. docs get the counts; the per-task table goes to --evidence (outside the
        repository: it describes patient anatomy)."""
        space = self.design_space()
        thinnest = None
        try:
            import re
            ods = [float(m.group(1)) for m in re.finditer(r"^\s*-\s*\[([0-9.]+),", space["text"], re.M)]
            thinnest = min(ods) / 2 + 0.2  # mm: the thinnest tube's radius plus the planner's clearance
        except (TypeError, ValueError):
            pass
        curved = space["curved"] if space else None
        bends = "the robots of the space bend a few times at most"
        if curved:
            tubes = "%d tubes of one curvature each" % curved
            if not space.get("sheath_curved"):
                tubes = "a straight sheath and " + tubes
            bends = "a robot of the space (%s: %s) bends at most %s on its way" % (
                space["name"], tubes, {1: "once", 2: "twice"}.get(curved, "%d times" % curved))
        lines, stages, narrower, devs_unsolved, devs_solved = [], {}, 0, [], []
        for pat in patients:
            d = self.designs().get(pat)
            if d is None:
                continue
            evaluated = d.get("evaluations")
            solved_ids = {r["id"] for r in rows_of.get(("design", pat), []) if r["status"] == "solved"}
            cl = None
            try:
                cl = json.load(open(os.path.join(self.machine["airways"], "medmpd", pat, "centreline.json")))
            except (OSError, ValueError, KeyError):
                pass
            for f in d.get("furthest", [])[:len(d.get("tasks", []))]:  # not the secondary tasks
                t = task_of.get(f["id"], {})
                dev = path_deviation(cl, t)
                if f["id"] in solved_ids:
                    if dev is not None:
                        devs_solved.append(dev)
                    continue
                if dev is not None:
                    devs_unsolved.append(dev)
                stage = f["stage"]
                stages[stage] = stages.get(stage, 0) + 1
                lumen = t.get("min_mesh_clearance_along_path_mm")
                if lumen is not None and thinnest is not None and lumen < thinnest:
                    narrower += 1
                lines.append([f["id"], "%g mm" % t.get("difficulty_level_mm", float("nan")), stage,
                              g(f.get("closest_tip_mm")) if stage == "out_of_reach" else "",
                              "%s (of %s)" % (g(lumen), g(thinnest)) if lumen is not None else "n/a",
                              g(dev), str(evaluated)])
        if not lines and not devs_solved:
            return
        self.md.append("\n**Evidence for the tasks the designs leave unsolved.** For each, the furthest "
                       "any of the designs the search evaluated got (`cannula design --json`, "
                       "`furthest`; `solved`: another design of the search solved it, and gave up "
                       "others for it): %s. The narrowest lumen along the task's centreline path (the task "
                       "file's `min_mesh_clearance_along_path_mm`) is narrower than the thinnest "
                       "catalogue tube's radius plus the planner's clearance (%s mm) for %d of them: "
                       "width alone rules out no task, so no task is shown out of reach of *every* "
                       "robot of the space. What the unsolved tasks share is the shape of the path: "
                       "its largest distance from the straight line between the base and the target "
                       "(from the centreline) is %s mm at the median for the unsolved tasks against "
                       "%s mm for the solved ones; %s. The "
                       "per-task table (patient anatomy: not in the repository) is written to "
                       "`%s`.\n"
                       % (", ".join("%s %d" % kv for kv in sorted(stages.items(), key=lambda kv: -kv[1])) or "none",
                          g(thinnest), narrower, g(median(devs_unsolved)), g(median(devs_solved)), bends,
                          self.shown_path(self.evidence) if self.evidence else "(no --evidence given)"))
        if self.evidence:
            os.makedirs(os.path.dirname(self.evidence) or ".", exist_ok=True)
            with open(self.evidence, "w") as out:
                out.write("# Real airways: the tasks the designs leave unsolved (%s)\n\n" % self.machine.get("date"))
                out.write(table(["task", "base depth", "furthest stage of any design", "closest tip (mm)",
                                 "narrowest lumen on the path (mm)", "path off the straight line (mm)",
                                 "designs evaluated"], lines) + "\n")

    # --- the seed's pictures -------------------------------------------------------------------
    def seed(self):
        self.md.append("## The seed's pictures\n")
        self.md.append(
            "Energy landscape of the 2-tube prototype (`environments/robots/seed_prototype.yaml`) "
            "at partial overlap (links 48.0 / 44.3 / 40.7 mm: translations -93.5, -170.5 mm), tube "
            "turned by 120, 160, 180 and 240 degrees against the wire (`cannula landscape --grid "
            "181 --range-deg 360`); contours of U(psi1, psi2) (J), the minima marked. Then the snap "
            "angle against the curved overlap (tube fully out, the wire's curve moved into the "
            "tube's): the closed form of `cannula bifurcation` and the first snap of `cannula "
            "sweep --steps 4000` turning the wire to -1000 degrees. (The shallow snaps near the "
            "cessation overlap are found at any `--steps`: at 29.8 mm of overlap, lambda = 1.004, "
            "and closer still, lambda = 1.0006, whose bistable window is 0.0015 deg wide; "
            "test_stability_suite's `AShallowSnapNearTheCessationOverlapIsReported` and "
            "`AFoldNarrowerThanTheSampleSpacingIsReported`.)\n")
        rows = []
        angles = [120, 160, 180, 240]
        have = [a for a in angles if os.path.exists(os.path.join(self.work, "landscape_%d.csv" % a))]
        for a in have:
            j = json.load(open(os.path.join(self.work, "landscape_%d.json" % a)))
            for m in j.get("minima", []):
                rows.append([a, "%.2f, %.2f" % tuple(m["psi_deg"]), g(m["energy_J"]),
                             g(m["stability_margin"])])
        self.md.append(table(["relative rotation (deg)", "minimum psi1, psi2 (deg)", "energy (J)",
                              "stability margin"], rows))
        self.md.append("")
        if self.plots and have:
            plt = self.plt
            import numpy as np

            fig, axes = plt.subplots(2, 2, figsize=(6.4, 5.6))
            for ax, a in zip(axes.flat, have):
                rs = read_csv(os.path.join(self.work, "landscape_%d.csv" % a))
                p1 = sorted({fnum(r["psi1_deg"]) for r in rs})
                p2 = sorted({fnum(r["psi2_deg"]) for r in rs})
                E = np.array([fnum(r["energy_J"]) for r in rs]).reshape(len(p1), len(p2))
                # Levels up to the median energy: the valleys, not the quadratic walls.
                levels = np.linspace(E.min(), np.percentile(E, 50), 25)
                cs = ax.contourf(p2, p1, E, levels=levels, cmap="viridis", extend="max")
                ax.contour(p2, p1, E, levels=levels, colors="k", linewidths=0.2)
                fig.colorbar(cs, ax=ax, shrink=0.8)
                j = json.load(open(os.path.join(self.work, "landscape_%d.json" % a)))
                for m in j.get("minima", []):
                    ax.plot(m["psi_deg"][1], m["psi_deg"][0], "r*", ms=9, mec="w")
                ax.set_title("relative rotation %d deg (%d minima)" % (a, len(j.get("minima", []))))
                ax.set_xlabel("psi2, wire (deg)")
                ax.set_ylabel("psi1, tube (deg)")
            self.save(fig, "seed_energy_landscape.png",
                      "Energy landscapes of the seed prototype at partial overlap (contours up to the median energy); red stars: minima")
        snap = read_csv(os.path.join(self.work, "snap.csv"))
        if snap:
            self.md.append(table(["curved overlap (mm)", "lambda", "snap, closed form (deg)",
                                  "snap, sweep (deg)"],
                                 [[g(fnum(r["curved_overlap_mm"])), g(fnum(r["lambda"])),
                                   r["snap_closed_deg"] or "none", r["snap_sweep_deg"] or "none"]
                                  for r in snap[::3]]))
            self.md.append("\n(every third row of the sweep over overlaps, 2.5 mm apart)\n")
            missed = [r for r in snap if r["snap_closed_deg"] and not r["snap_sweep_deg"]]
            for r in missed:
                self.md.append(
                    "At %s mm of curved overlap (lambda = %s, just above 1) the closed form gives a "
                    "snap at %s deg but the sweep reports none: so close to the cessation overlap "
                    "the fold is so shallow that the state after it lies within the sweep's "
                    "snap threshold of the state before.\n" % (
                        g(fnum(r["curved_overlap_mm"])), g(fnum(r["lambda"]), 5), r["snap_closed_deg"]))
        if self.plots and snap:
            plt = self.plt
            fig, ax = plt.subplots(figsize=(5.5, 3.4))
            cl = [(fnum(r["curved_overlap_mm"]), fnum(r["snap_closed_deg"])) for r in snap if r["snap_closed_deg"]]
            sw = [(fnum(r["curved_overlap_mm"]), fnum(r["snap_sweep_deg"])) for r in snap if r["snap_sweep_deg"]]
            if cl:
                ax.plot(*zip(*cl), "-", label="closed form arccos(-1/lambda) + sqrt(lambda^2 - 1)")
            if sw:
                ax.plot(*zip(*sw), "o", ms=4, mfc="none", label="numerical sweep (first snap)")
            ax.axhline(180, color="grey", lw=0.5)
            ax.set_xlabel("curved overlap (mm)")
            ax.set_ylabel("snap: relative rotation (deg)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
            self.save(fig, "seed_snap_angle.png", "Snap angle of the seed prototype against curved overlap")

    # --- the viewer ----------------------------------------------------------------------------
    def viewer(self):
        v = os.path.join(self.work, "view")
        self.md.append("## Seeing it: `cannula view`\n")
        if not os.path.isdir(v) or os.path.exists(os.path.join(v, "skipped")):
            self.md.append("Skipped: headless Chromium was missing when the report ran "
                           "(`apt-get install chromium chromium-driver python3-selenium`).\n")
            return
        self.md.append(
            "Pages written by `cannula view` and opened in Debian's Chromium, headless, WebGL on "
            "SwiftShader (a software renderer on the CPU; no GPU was measured). Stills of the default example's plan (`cannula plan --iterations 3000 "
            "--seed 1`, the same on any machine) in the synthetic bronchial tree: at its end, "
            "framing the robot, and half-way, the whole tree. Red: the point of least clearance "
            "and its segment to the wall; green: the target and its tolerance; under the view, "
            "clearance and stability margin over time with the planning limits dashed.\n")
        for name, caption in (("view_example.png", "cannula view: the default example's plan at its end"),
                              ("view_tree.png", "cannula view: the same plan half-way, the whole synthetic tree")):
            src = os.path.join(v, name)
            if os.path.exists(src):
                shutil.copyfile(src, os.path.join(self.out, name))
                self.md.append("![%s](%s)\n\n*%s*\n" % (caption, name, caption))
                self.figures.append(name)
        rows = []
        for key, label in (("example", "default example"), ("long_rrtconnect", "rrtconnect, unsimplified"),
                           ("long_kpiece", "kpiece, unsimplified"), ("real", "Med-MPD, the first solved task")):
            lp, vp = os.path.join(v, "load_%s.json" % key), os.path.join(v, "%s.view.json" % key)
            if not (os.path.exists(lp) and os.path.exists(vp)):
                continue
            ld, vd = json.load(open(lp)), json.load(open(vp))
            rows.append([label, vd["triangles"], vd["states"], "%.1f" % (vd["bytes"] / 2 ** 20),
                         "%.0f (%.0f)" % (ld["first_ms"], ld.get("arrived_first_ms", float("nan"))),
                         "%.0f (%.0f)" % (ld["median_ms"], ld.get("arrived_median_ms", float("nan"))),
                         "%.0f" % ld["frame_ms"]])
            if key == "long_rrtconnect":
                self.headline.append(["Viewer (%d triangles, %d waypoints, SwiftShader)" % (vd["triangles"], vd["states"]),
                                      "first frame %.2f s after navigation (median of %d loads; %.1f s in a "
                                      "browser just started, %.1f s of it before the page had arrived)" % (
                                          ld["median_ms"] / 1e3, ld["runs"] - 1, ld["first_ms"] / 1e3,
                                          ld.get("arrived_first_ms", float("nan")) / 1e3)])
            renderer, browser = ld.get("renderer"), ld.get("browser")
        if rows:
            self.md.append(
                "\nLoad time: from the start of navigation to the first frame drawn "
                "(`window.cannulaView.loadMs`), the first load in a browser just started and the "
                "median of 5 more in the same browser, in brackets when the page's last byte had arrived "
                "(`performance.timing.responseEnd`: the browser's own part, before any of the page's "
                "code runs); one frame: drawn and read back, median of 7 "
                "times along the trajectory, 1000 x 760 pixels (`scripts/headless_view.py "
                "load-time`). Renderer: %s; Chromium %s.\n" % (renderer, browser))
            self.md.append(table(["page", "triangles", "waypoints", "page (MiB)", "first load, ms (arrived)",
                                  "load median, ms (arrived)", "one frame (ms)"], rows,
                                 ["---"] + ["---:"] * 6))
        if os.path.exists(os.path.join(v, "real.view.json")):
            self.md.append("\nThe real-airway still is written to `build/report/view_real_airway.png` "
                           "and is not in the repository (it shows patient anatomy).\n")
        self.md.append("")

    def shown_path(self, path):
        """The path relative to the repository (the report's output folder is docs/), so that the
        page names no folder of the machine it ran on: beside the repository (../shared/...) as
        it is; further out (a scratch build folder) only its last two parts, after ".../"."""
        repo = os.path.dirname(os.path.abspath(self.out))
        rel = os.path.relpath(os.path.normpath(path), repo)
        parts = rel.split(os.sep)
        if parts[:2] == [os.pardir, os.pardir]:
            return os.path.join("...", *parts[-2:])
        return rel

    def write(self, readme):
        m = self.machine
        head = ["# Benchmarks of cannula\n",
                "Generated by `bench/report%s` on %s. Machine: %s cores, %s GiB, CPU \"%s\", %s; "
                "compiler %s; commit %s; load average at the start %s. Light runs use fewer "
                "repetitions and samples than `--full` (see `bench/report --help`). Times on a "
                "shared virtual machine vary by about +-15 %% between runs: compare within one "
                "report.\n" % (" --full" if m.get("mode") == "full" else "", m.get("date"),
                              m.get("cores"), m.get("memory_gib"), m.get("cpu") or "unknown",
                              m.get("os"), m.get("compiler"), m.get("commit"), m.get("load")),
                "Real airways: %s.\n" % (("read from `%s`" % self.shown_path(m["airways"])) if m.get("airways")
                                        else "**absent** (collision and planning on the synthetic airways only)"),
                "" if self.plots else "**No plots**: matplotlib is missing for the Python that ran the "
                "report (`apt-get install python3-matplotlib`, then rerun `bench/report`).\n",
                "## Headline\n", self.headline_md(), ""]
        text = "\n".join(head + self.md) + "\n"
        with open(os.path.join(self.out, "benchmarks.md"), "w") as f:
            f.write(text)
        if readme and os.path.exists(readme):
            s = open(readme).read()
            if BEGIN in s and END in s:
                a, b = s.index(BEGIN) + len(BEGIN), s.index(END)
                block = "\n%s (%s, %s cores, \"%s\"; regenerate with `bench/report`):\n\n%s\n" % (
                    "Headline figures", m.get("date"), m.get("cores"), m.get("cpu") or "unknown",
                    self.headline_md())
                with open(readme, "w") as f:
                    f.write(s[:a] + block + s[b:])
            else:
                print("report_plots: %s has no %s ... %s markers: README not updated" % (readme, BEGIN, END),
                      file=sys.stderr)

    def write_section(self, readme, prefix):
        """Replaces one section (self.md, from its '## ' heading to the next) of an existing
        benchmarks.md, and the headline rows whose area starts with `prefix` there and in the
        README's headline block."""
        path = os.path.join(self.out, "benchmarks.md")
        text = open(path).read()
        heading = self.md[0].strip()
        new = "\n".join(self.md).rstrip("\n") + "\n\n"
        if heading + "\n" in text:
            a = text.index(heading + "\n")
            b = text.find("\n## ", a + len(heading))
            text = text[:a] + new + (text[b + 1:] if b >= 0 else "")
        else:
            text = text.rstrip("\n") + "\n\n" + new
        rows = ["| " + " | ".join(r) + " |" for r in self.headline]

        def splice(t):
            lines = t.split("\n")
            at = [i for i, l in enumerate(lines) if l.startswith("| " + prefix)]
            if not at:
                return t
            kept = [l for i, l in enumerate(lines) if i not in at]
            return "\n".join(kept[:at[0]] + rows + kept[at[0]:])

        with open(path, "w") as f:
            f.write(splice(text))
        if readme and os.path.exists(readme):
            s = open(readme).read()
            if BEGIN in s and END in s:
                a, b = s.index(BEGIN), s.index(END)
                with open(readme, "w") as f:
                    f.write(s[:a] + splice(s[a:b]) + s[b:])

    def headline_md(self):
        return table(["area", "result"], self.headline, ["---", "---"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work")
    ap.add_argument("out")
    ap.add_argument("--plots", type=int, default=1)
    ap.add_argument("--readme")
    ap.add_argument("--section", choices=["real_airways"],
                    help="report this section only, replacing it in OUT/benchmarks.md")
    ap.add_argument("--evidence", help="where the per-task evidence of the real airways goes")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    r = Report(a.work, a.out, bool(a.plots), a.section, a.evidence)
    if a.section:
        if not os.path.exists(os.path.join(a.out, "benchmarks.md")):
            sys.exit("report_plots: --section needs an existing %s/benchmarks.md" % a.out)
        getattr(r, a.section)()
        r.write_section(a.readme, "Real airways")
        return
    for step in (r.fk, r.jacobian, r.cosserat, r.ik, r.collision, r.planning, r.real_airways, r.seed,
                 r.viewer):
        try:
            step()
        except Exception as e:  # one missing input must not lose the rest of the report
            r.md.append("\n**%s: not reported** (%s: %s)\n" % (step.__name__, type(e).__name__, e))
            print("report_plots: %s failed: %s" % (step.__name__, e), file=sys.stderr)
    r.write(a.readme)
    for f in r.figures:
        size = os.path.getsize(os.path.join(a.out, f))
        print("report_plots: %s (%d kB)" % (f, size // 1024), file=sys.stderr)


if __name__ == "__main__":
    main()
