#!/usr/bin/python3
"""Figure of the prediction study (bench/prediction_study.cc): which prediction holds.

Reads DIR/prediction_study.json and writes OUT (default DIR/prediction_study.png): one panel per
cable stiffness, the rod mass (log scale) across, and for each prediction (weightless score,
gravity-aware score, quasi-static and momentum-aware landing = rest face, touchdown face,
viability) the fraction of the steps
whose MuJoCo simulation matches it. Cells without a valid simulation are left out.

Usage: scripts/prediction_study_figure.py DIR [--out FILE]
Exit status: 0 written, 2 bad input, 4 matplotlib missing.
"""
import argparse
import json
import math
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:  # pragma: no cover
    print("prediction_study_figure.py: matplotlib is missing (apt-get install python3-matplotlib)",
          file=sys.stderr)
    sys.exit(4)

PREDICTIONS = [("weightless", "weightless score", "-o"), ("gravity", "gravity-aware score", "-s"),
               ("landing", "quasi-static landing (rest face)", "-^"),
               ("momentum_landing", "momentum-aware landing (rest face)", "-v"),
               ("touchdown", "landing (touchdown)", ":^"),
               ("viability", "viability", "-D")]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir")
    parser.add_argument("--out")
    args = parser.parse_args()
    try:
        with open(f"{args.dir}/prediction_study.json") as f:
            study = json.load(f)
        cells = study["cells"]
    except (OSError, ValueError, KeyError) as e:
        print(f"prediction_study_figure.py: {args.dir}/prediction_study.json: {e}", file=sys.stderr)
        return 2
    stiffness = sorted({c["stiffness_n_per_m"] for c in cells})
    if not stiffness:
        print("prediction_study_figure.py: no cells", file=sys.stderr)
        return 2
    fig, axes = plt.subplots(1, len(stiffness), figsize=(4.2 * len(stiffness), 3.6), sharey=True,
                             squeeze=False)
    for ax, k in zip(axes[0], stiffness):
        rows = sorted((c for c in cells if c["stiffness_n_per_m"] == k), key=lambda c: c["rod_mass_kg"])
        for key, label, style in PREDICTIONS:
            points = [(c["rod_mass_kg"], c.get(key)) for c in rows
                      if c.get(key) is not None and not math.isnan(c[key])]
            if points:
                ax.plot([p[0] for p in points], [p[1] for p in points], style, label=label)
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("rod mass [kg]")
        ax.set_title(f"cable stiffness {k:g} N/m")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fraction of steps where it holds")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    fig.suptitle("Which prediction holds in MuJoCo (six-strut ball, steps from zero actuation)")
    fig.tight_layout()
    out = args.out or f"{args.dir}/prediction_study.png"
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
