#!/usr/bin/python3
"""Plots the search strategies' best valid score against equilibrium solves and against wall time.

Reads curves.csv written by bench/strategy_benchmark (columns strategy, seed, solves, time_s,
best_score: the best valid score after each solve) and writes best_vs_solves.png and
best_vs_time.png beside it (or under --out). One colour per strategy: a thin line per seed and a
thick line for the median over the seeds (at each solve count, over the seeds that have a valid
candidate by then). Dashed horizontal lines mark the target scores (default -0.03 and -0.05 m)
and, for reference, the paper's best (-0.0079 m after 2,000 solves).

Usage: scripts/plot_strategies.py strategy_benchmark/curves.csv [--out DIR]
           [--targets -0.03,-0.05] [--ymin Y] [--ymax Y]
Uses Debian's /usr/bin/python3 with matplotlib (python3-matplotlib).
"""
import argparse
import collections
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PAPER_BEST = -0.0079  # m, Sect. 5: the evolution's best after 20 x 100 solves


def read_curves(path):
    """{strategy: {seed: [(solves, time_s, best_score), ...]}} in file order."""
    curves = collections.OrderedDict()
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        required = {"strategy", "seed", "solves", "time_s", "best_score"}
        if not required.issubset(reader.fieldnames or []):
            sys.exit(f"{path}: needs the columns {sorted(required)}")
        for row in reader:
            best = float(row["best_score"])
            if not math.isfinite(best):
                continue
            curves.setdefault(row["strategy"], collections.OrderedDict()).setdefault(
                int(row["seed"]), []).append((int(row["solves"]), float(row["time_s"]), best))
    return curves


def median(values):
    values = sorted(values)
    n = len(values)
    return values[n // 2] if n % 2 else 0.5 * (values[n // 2 - 1] + values[n // 2])


def step_value(points, x, index):
    """The best score of a curve at abscissa x (column `index`), or None before its first point."""
    value = None
    for p in points:
        if p[index] > x:
            break
        value = p[2]
    return value


def plot(curves, index, xlabel, filename, args):
    fig, ax = plt.subplots(figsize=(9, 5.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (strategy, seeds) in enumerate(curves.items()):
        colour = colours[k % len(colours)]
        for points in seeds.values():
            xs = [p[index] for p in points]
            ys = [p[2] for p in points]
            ax.step(xs, ys, where="post", color=colour, alpha=0.25, linewidth=0.8)
        grid = sorted({p[index] for points in seeds.values() for p in points})
        if len(grid) > 400:  # thin the grid for the median line
            step = len(grid) / 400.0
            grid = [grid[int(i * step)] for i in range(400)] + [grid[-1]]
        xs, ys = [], []
        for x in grid:
            values = [v for v in (step_value(points, x, index) for points in seeds.values())
                      if v is not None]
            if values:
                xs.append(x)
                ys.append(median(values))
        ax.step(xs, ys, where="post", color=colour, linewidth=2.2,
                label=f"{strategy} (median of {len(seeds)})")
    for t in args.targets:
        ax.axhline(t, color="grey", linestyle="--", linewidth=0.8)
    ax.axhline(PAPER_BEST, color="black", linestyle=":", linewidth=0.8,
               label="paper's best (-0.0079 m)")
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("best valid score [m]")
    if args.ymin is not None or args.ymax is not None:
        ax.set_ylim(args.ymin, args.ymax)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Six-strut ball, rod radius 6.35 mm: best valid score")
    fig.tight_layout()
    fig.savefig(filename, dpi=130)
    plt.close(fig)
    print(f"wrote {filename}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("curves", help="curves.csv from bench/strategy_benchmark")
    parser.add_argument("--out", help="output folder (default: beside curves.csv)")
    parser.add_argument("--targets", default="-0.03,-0.05", help="target scores, m")
    parser.add_argument("--ymin", type=float)
    parser.add_argument("--ymax", type=float)
    args = parser.parse_args()
    args.targets = [float(t) for t in args.targets.split(",") if t]
    curves = read_curves(args.curves)
    if not curves:
        sys.exit(f"{args.curves}: no finite best scores to plot")
    out = args.out or os.path.dirname(os.path.abspath(args.curves))
    os.makedirs(out, exist_ok=True)
    plot(curves, 0, "equilibrium solves", os.path.join(out, "best_vs_solves.png"), args)
    plot(curves, 1, "wall time [s]", os.path.join(out, "best_vs_time.png"), args)


if __name__ == "__main__":
    main()
