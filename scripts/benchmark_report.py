#!/usr/bin/python3
"""Regenerates BENCHMARKS.md from the outputs of scripts/benchmarks.sh.

Usage: benchmark_report.py OUT_DIR BUILD_DIR REPORT.md
OUT_DIR holds <binary>.json (Google Benchmark JSON), <binary>.txt (console output) and
commands.txt (one command per line); BUILD_DIR's CMakeCache.txt gives compiler and flags.
Plots (PNG, matplotlib) are written beside the report under bench_plots/.
"""
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
from collections import defaultdict

GBENCH = ["dr_benchmark", "equilibrium_benchmark", "growth_benchmark"]
DRIVERS = ["paper_reproduction_benchmark", "strategy_benchmark", "step_benchmark", "mujoco_benchmark",
           "step_simulation_benchmark", "solver_sweep_benchmark", "sweep_benchmark"]
# Baseline: the paper's dynamic relaxation (its rod force, eqs. (11)-(12), Table 1's parameters)
# on the six-strut ball: dr_benchmark's BM_PaperRodForce, measured in the same run.
BASELINE = "BM_PaperRodForce"


def cmake_cache(build_dir):
    values = {}
    path = os.path.join(build_dir, "CMakeCache.txt")
    if os.path.exists(path):
        for line in open(path):
            m = re.match(r"^([A-Za-z_]+):[A-Z]+=(.*)$", line.strip())
            if m:
                values[m.group(1)] = m.group(2)
    return values


def load(out_dir, name):
    path = os.path.join(out_dir, name + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def per_case(data):
    """run_name -> list of iteration entries (one per repetition)."""
    cases = defaultdict(list)
    order = []
    for b in data["benchmarks"]:
        if b.get("run_type") != "iteration" or b.get("error_occurred"):
            continue
        name = b.get("run_name", b["name"])
        if name not in cases:
            order.append(name)
        cases[name].append(b)
    return order, cases


def to_ms(b):
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b.get("time_unit", "ns")]
    return b["real_time"] * scale


def fmt(x):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if abs(x) >= 100:
        return f"{x:,.0f}"
    if abs(x) >= 1:
        return f"{x:.2f}"
    return f"{x:.3g}"


COUNTER_KEYS = ["members", "solver_iterations", "iterations", "us_per_equil", "ns_per_iter",
                "us_per_iteration", "heap_peak_kb", "allocations", "median_us", "iterations_median",
                "iterations_p95", "peaks", "vs_baseline", "x_newton", "x_dr_paper", "mean_us"]


def table(order, cases, baseline_ms):
    keys = [k for k in COUNTER_KEYS if any(k in b for n in order for b in cases[n])]
    head = "| case | reps | median time (ms) | spread (min-max, ms) | x baseline | " + \
        " | ".join(keys) + " |"
    lines = [head, "|" + "---|" * (5 + len(keys))]
    for n in order:
        times = [to_ms(b) for b in cases[n]]
        med = statistics.median(times)
        row = [n, str(len(times)), fmt(med), f"{fmt(min(times))}-{fmt(max(times))}",
               fmt(med / baseline_ms) if baseline_ms else "n/a"]
        for k in keys:
            vals = [b[k] for b in cases[n] if k in b]
            row.append(fmt(statistics.median(vals)) if vals else "")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def loglog_slope(points):
    xs = [math.log(x) for x, _ in points]
    ys = [math.log(y) for _, y in points]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx else float("nan")


def growth(order, cases):
    series = defaultdict(list)
    for n in order:
        m = re.match(r"BM_Tower/([a-z_]+)/\d+", n)
        if not m:
            continue
        ns = statistics.median(b["ns_per_iter"] for b in cases[n])
        us = statistics.median(b["us_per_equil"] for b in cases[n])
        heap = statistics.median(b.get("heap_peak_kb", float("nan")) for b in cases[n])
        members = cases[n][0]["members"]
        series[m.group(1)].append((members, ns, us, heap))
    return series


def plot(series, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for solver, pts in sorted(series.items()):
        xs = [p[0] for p in pts]
        axes[0].loglog(xs, [p[1] for p in pts], "o-", label=solver)
        axes[1].loglog(xs, [p[2] for p in pts], "o-", label=solver)
    axes[0].set_xlabel("members (rods + cables)")
    axes[0].set_ylabel("ns per iteration")
    axes[1].set_xlabel("members (rods + cables)")
    axes[1].set_ylabel("us per equilibrium")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle("Stacked prism towers (4 struts per stage)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return True


def median_of(data, name, key):
    if not data:
        return None
    _, cases = per_case(data)
    if name not in cases:
        return None
    vals = [b[key] for b in cases[name] if key in b]
    return statistics.median(vals) if vals else None


def goals(out_dir):
    """The issue's speed goals, each with the number measured in this run."""
    dr = load(out_dir, "dr_benchmark")
    eq = load(out_dir, "equilibrium_benchmark")
    rows = []
    paper_it = median_of(dr, "BM_Projection", "iterations_median")
    fast_it = median_of(dr, "BM_StiffnessMasses", "iterations_median")
    paper_us = median_of(dr, "BM_Projection", "median_us")
    fast_us = median_of(dr, "BM_StiffnessMasses", "median_us")
    if paper_it and fast_it:
        rows.append(f"| DR with better damping (stiffness masses + back-step) needs >= 3x fewer "
                    f"iterations than the paper's settings, same residual (1e-4 N) | "
                    f"{fmt(fast_it)} vs {fmt(paper_it)} iterations: **{paper_it / fast_it:.1f}x** fewer; "
                    f"{fmt(fast_us)} vs {fmt(paper_us)} us ({paper_us / fast_us:.1f}x) |")
    newton_us = median_of(eq, "BM_Newton", "median_us")
    if newton_us:
        rows.append(f"| `newton` <= 50 us per equilibrium (six-strut ball, 1e-9 N) | "
                    f"**{fmt(newton_us)} us** median |")
    path = os.path.join(out_dir, "paper_reproduction_benchmark.txt")
    if os.path.exists(path):
        text = open(path).read()
        m = re.search(r"^\s+checked: mean wall time\s+1 thr ([0-9.]+) s", text, re.M)
        c = re.search(r"^\s+checked: mean CPU time\s+1 thr ([0-9.]+) s", text, re.M)
        t2 = re.search(r"^\s+checked: mean wall time.*?2 thr ([0-9.]+) s \(x([0-9.]+)\)", text, re.M)
        if m:
            rows.append(f"| the paper's experiment (2,000 equilibria, DR at Table 1) <= 0.5 s on one "
                        f"thread | **{m.group(1)} s** wall, {c.group(1) if c else 'n/a'} s CPU |")
        if t2:
            rows.append(f"| the same on two threads | {t2.group(1)} s (x{t2.group(2)} vs one thread) |")
    if not rows:
        return []
    return ["## Speed goals (issue 4), measured in this run", "",
            "| goal | measured |", "|---|---|"] + rows + [""]


def main():
    out_dir, build_dir, report = sys.argv[1:4]
    cache = cmake_cache(build_dir)
    compiler = cache.get("CMAKE_CXX_COMPILER", "c++")
    try:
        version = subprocess.run([compiler, "--version"], capture_output=True,
                                 text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        version = compiler
    build_type = cache.get("CMAKE_BUILD_TYPE", "")
    flags = (cache.get("CMAKE_CXX_FLAGS", "") + " " +
             cache.get("CMAKE_CXX_FLAGS_" + build_type.upper(), "")).strip()
    commands = open(os.path.join(out_dir, "commands.txt")).read().strip() \
        if os.path.exists(os.path.join(out_dir, "commands.txt")) else ""
    load_avg = open(os.path.join(out_dir, "loadavg.txt")).read().strip() \
        if os.path.exists(os.path.join(out_dir, "loadavg.txt")) else "n/a"

    md = ["# Benchmarks", "",
          "Generated by `scripts/benchmarks.sh` (which calls `scripts/benchmark_report.py`); "
          "do not edit by hand.", "",
          "## Machine", "",
          f"- CPU cores: {os.cpu_count()} ({platform.processor() or platform.machine()}), "
          f"load average at start: {load_avg}",
          f"- Compiler: {version}; build type {build_type}; flags `{flags}`",
          "- **Noisy**: a 2-core machine shared with other engineers' builds while this ran; "
          "medians over repetitions are reported with their min-max spread, and ratios are "
          "against a baseline measured in the same run.", "",
          ] + ([f"- Note: {os.environ['BENCH_NOTE']}"] if os.environ.get("BENCH_NOTE") else []) + [
          "", "## Commands", "", "```", commands, "```", ""]

    baseline_ms = None
    dr = load(out_dir, "dr_benchmark")
    if dr:
        order, cases = per_case(dr)
        if order:
            baseline_name = BASELINE if BASELINE in cases else order[0]
            baseline_ms = statistics.median(to_ms(b) for b in cases[baseline_name])
            md += ["Baseline: `" + baseline_name + "` (dr_benchmark: the paper's dynamic "
                   "relaxation, its rod force and Table 1's parameters, on the six-strut ball), median "
                   f"{fmt(baseline_ms)} ms per benchmark iteration (one equilibrium). The "
                   "\"x baseline\" column is each case's median time over that.", ""]

    md += goals(out_dir)

    meanings = {
        "dr_benchmark": "DR on the six-strut ball under random forces; one iteration = one equilibrium.",
        "equilibrium_benchmark": "Every registered solver on the six-strut ball and on the NTRT models "
                                 "(3-prism, 12-strut ball 12BarCube, SuperBall, 6BarSphere; BM_Model*/0..3), "
                                 "Newton dense/sparse on prisms, implicit gradients.",
        "growth_benchmark": "DR and Newton (dense, sparse) on stacked prism towers of 40-1,000 members; one iteration = one equilibrium.",
    }
    md += ["## Column meanings", "",
           "- median time: median over repetitions of Google Benchmark's real time per iteration (ms).",
           "- spread: smallest and largest repetition.",
           "- members: rods + cables; solver_iterations: solver iterations per equilibrium (DR steps, Newton steps).",
           "- iterations: dr_benchmark's counter (mean DR iterations per equilibrium); elsewhere (no such "
           "counter) Google Benchmark's loop count.",
           "- us_per_equil: wall time per equilibrium (us); ns_per_iter: that over the iterations (ns).",
           "- heap_peak_kb: the most heap bytes live at once during one (checking) solve above what was live "
           "before it, kB; allocations: heap allocations of that solve. Every malloc/free of the process is "
           "counted (bench/heap_counter.h), so the numbers are exact and repeatable, unlike RSS.",
           "- us_per_iteration, x_dr_paper (equilibrium_benchmark, NTRT models): time per solver iteration, and "
           "the median relative to DR with the paper's parameters on the same model in the same run.",
           "- median_us / iterations_median / peaks / vs_baseline / x_newton: as documented at the top of each benchmark source.",
           ""]
    for name in GBENCH:
        data = load(out_dir, name)
        md += [f"## {name}", "", meanings[name], ""]
        if not data:
            md += ["Not run (binary missing or failed); see the console output below.", ""]
            continue
        order, cases = per_case(data)
        md += [table(order, cases, baseline_ms), ""]
        errors = [b["name"] for b in data["benchmarks"] if b.get("error_occurred")]
        if errors:
            md += ["Cases that stopped with an error (not equilibria, not timed): " +
                   ", ".join(f"`{e}`" for e in sorted(set(errors))), ""]
        if name == "growth_benchmark":
            series = growth(order, cases)
            md += ["### Growth exponents", "",
                   "Least-squares slope of log(ns per iteration) and of log(us per equilibrium) "
                   "against log(members):", "",
                   "| solver | sizes | members | p (time/iteration) | p (time/equilibrium) | p (heap peak) |",
                   "|---|---|---|---|---|---|"]
            for solver, pts in sorted(series.items()):
                if len(pts) < 2:
                    continue
                md.append(f"| {solver} | {len(pts)} | {pts[0][0]:.0f}-{pts[-1][0]:.0f} | "
                          f"{loglog_slope([(p[0], p[1]) for p in pts]):.2f} | "
                          f"{loglog_slope([(p[0], p[2]) for p in pts]):.2f} | "
                          f"{loglog_slope([(p[0], p[3]) for p in pts if p[3] > 0]):.2f} |")
            md.append("")
            plot_dir = os.path.join(os.path.dirname(os.path.abspath(report)), "bench_plots")
            os.makedirs(plot_dir, exist_ok=True)
            if plot(series, os.path.join(plot_dir, "growth.png")):
                md += ["![growth](bench_plots/growth.png)", ""]
    for name in DRIVERS:
        path = os.path.join(out_dir, name + ".txt")
        md += [f"## {name}", ""]
        if os.path.exists(path):
            text = open(path).read().strip()
            lines = text.splitlines()
            if len(lines) > 60:
                text = "\n".join(lines[-60:])
                md.append("(last 60 lines of the console output)")
            md += ["```", text, "```", ""]
            if name == "strategy_benchmark":
                plot_dir = os.path.join(os.path.dirname(os.path.abspath(report)), "bench_plots")
                for png, title in (("best_vs_solves.png", "best valid score against solves"),
                                   ("best_vs_time.png", "best valid score against wall time")):
                    if os.path.exists(os.path.join(plot_dir, png)):
                        md += [f"![{title}](bench_plots/{png})", ""]
        else:
            md += ["Not run.", ""]
    with open(report, "w") as f:
        f.write("\n".join(md))


if __name__ == "__main__":
    main()
