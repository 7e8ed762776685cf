#!/usr/bin/env python3
"""Draws the paper's figures from a `tensegrity reproduce` (or `search`) output directory.

Usage: figures.py DIR [--generations 1,5,10,19]

Reads DIR/result.json (the schema is in docs/results.md) and writes PNG files into DIR:
  fig2_dr_convergence.png   kinetic energy and summed nodal force over DR iterations (paper Fig. 2)
  fig5_generation_K.png ... score distribution of chosen generations (paper Figs. 5-8)
  fig9_min_score.png        minimum (and mean) score per generation (paper Fig. 9)
  fig10_best_equilibrium.png three views of the best equilibrium, resting on its support face
                             (paper Fig. 10)
Needs Debian's python3-matplotlib; exits non-zero with a message when it is missing.
"""
import argparse
import json
import math
import os
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)
except ImportError as error:  # pragma: no cover
    sys.exit(f"figures.py: matplotlib is not available ({error}); install python3-matplotlib")


def finite(values):
    return [v for v in values if v is not None and isinstance(v, (int, float)) and math.isfinite(v)]


def save(fig, directory, name):
    path = os.path.join(directory, name)
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=130, bbox_inches="tight")
    os.replace(tmp, path)
    plt.close(fig)
    print(f"wrote {path}")


def fig2(result, directory):
    trace = result.get("best", {}).get("trace")
    if not trace:
        print("fig2: result has no DR trace (best.trace); skipped")
        return
    ke = trace["kinetic_energy"]
    force = trace["force_sum"]
    it = list(range(1, len(ke) + 1))
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax1.plot(it, ke, color="tab:blue", lw=1)
    ax1.set_ylabel("kinetic energy [J]")
    ax1.set_yscale("symlog", linthresh=1e-12)
    for p in trace.get("peaks", []):
        ax1.axvline(p, color="0.85", lw=0.5, zorder=0)
    ax2.plot(it, force, color="tab:red", lw=1)
    ax2.set_yscale("log")
    ax2.set_ylabel("sum of nodal force magnitudes [N]")
    ax2.set_xlabel("iteration")
    ax1.set_title("Dynamic relaxation with kinetic damping (best sample); grey lines: energy peaks")
    save(fig, directory, "fig2_dr_convergence.png")


def fig_generation(result, directory, k, figure_number):
    gens = result["generations"]
    if k < 1 or k > len(gens):
        print(f"generation {k}: not in the result ({len(gens)} generations); skipped")
        return
    g = gens[k - 1]
    scores = [s if s is not None else float("nan") for s in g["scores"]]
    valid = g.get("valid", [True] * len(scores))
    xs = list(range(1, len(scores) + 1))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [2, 1]})
    ok_x = [x for x, s, v in zip(xs, scores, valid) if v and math.isfinite(s)]
    ok_y = [s for s, v in zip(scores, valid) if v and math.isfinite(s)]
    bad_x = [x for x, s, v in zip(xs, scores, valid) if (not v) and math.isfinite(s)]
    bad_y = [s for s, v in zip(scores, valid) if (not v) and math.isfinite(s)]
    ax1.scatter(ok_x, ok_y, s=12, color="tab:blue", label="valid sample")
    if bad_x:
        ax1.scatter(bad_x, bad_y, s=12, marker="x", color="0.6", label="invalid (rods too close)")
    if ok_y:
        best = min(range(len(ok_y)), key=lambda i: ok_y[i])
        ax1.scatter([ok_x[best]], [ok_y[best]], s=40, color="red", zorder=3, label="minimum")
    ax1.axhline(0, color="k", lw=0.6)
    ax1.set_xlabel("sample")
    ax1.set_ylabel("score [m]")
    failures = g.get("failures", 0)
    ax1.set_title(f"Generation {k}: {len(scores)} samples, {failures} not converged")
    ax1.legend(fontsize=8)
    if ok_y:
        ax2.hist(ok_y, bins=20, orientation="horizontal", color="tab:blue", alpha=0.8)
        ax2.set_ylim(ax1.get_ylim())
    ax2.set_xlabel("count")
    ax2.set_title("distribution")
    save(fig, directory, f"fig{figure_number}_generation_{k}.png")


def fig9(result, directory):
    gens = result["generations"]
    xs = list(range(1, len(gens) + 1))
    mins = [g["min"] if g["min"] is not None else float("nan") for g in gens]
    means = [g["mean"] if g["mean"] is not None else float("nan") for g in gens]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(xs, mins, "o-", color="red", label="minimum score")
    ax.plot(xs, means, "s--", color="tab:blue", ms=4, label="mean score")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("generation")
    ax.set_ylabel("score [m]")
    ax.set_xticks(xs)
    ax.legend()
    ax.set_title("Evolution of the scores over generations")
    save(fig, directory, "fig9_min_score.png")


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b):
    return sum(a[i] * b[i] for i in range(3))


def normalize(a):
    n = math.sqrt(dot(a, a))
    return [x / n for x in a]


def fig10(result, directory):
    model = result["model"]
    best = result["best"]
    nodes = best["nodes"]
    com = best.get("center_of_mass")
    if com is None:
        com = [sum(p[i] for p in nodes) / len(nodes) for i in range(3)]
    face_nodes = best.get("face_nodes")
    # Put the support face on the ground: its plane becomes z = 0 with the structure above it.
    if face_nodes:
        a, b, c = (nodes[i] for i in face_nodes)
        n = normalize(cross(sub(b, a), sub(c, a)))
        if dot(n, sub(com, a)) < 0:
            n = [-x for x in n]
        ex = normalize(sub(b, a))
        ey = cross(n, ex)

        def tf(p):
            d = sub(p, a)
            return [dot(d, ex), dot(d, ey), dot(d, n)]
    else:
        def tf(p):
            return list(p)
    pts = [tf(p) for p in nodes]
    c_t = tf(com)
    views = [("Perspective view", 25, -60), ("Side view", 0, -90), ("Top view", 90, -90)]
    fig = plt.figure(figsize=(15, 5))
    for k, (title, elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        for (i, j) in model["rods"]:
            ax.plot(*zip(pts[i], pts[j]), color="k", lw=3)
        for (i, j) in model["cables"]:
            ax.plot(*zip(pts[i], pts[j]), color="tab:gray", lw=0.8, ls="--")
        ax.scatter(*zip(*pts), color="red", s=14)
        ax.scatter([c_t[0]], [c_t[1]], [c_t[2]], color="blue", marker="*", s=120)
        if face_nodes:
            tri = [pts[i] for i in face_nodes]
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            ax.add_collection3d(Poly3DCollection([tri], color="0.6", alpha=0.5))
            # Ground projection of the CoM (GCoM).
            ax.scatter([c_t[0]], [c_t[1]], [0], color="blue", marker="*", s=60, alpha=0.6)
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        try:
            ax.set_box_aspect((1, 1, 1))
        except AttributeError:
            pass
        lo = min(min(p) for p in pts)
        hi = max(max(p) for p in pts)
        ax.set_xlim(lo, hi)
        ax.set_ylim(lo, hi)
        ax.set_zlim(lo, hi)
    score = best.get("score")
    fig.suptitle(f"Best equilibrium: score {score:.4f} m (rods black, cables dashed, "
                 f"nodes red, CoM blue star, support triangle grey)")
    save(fig, directory, "fig10_best_equilibrium.png")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    parser.add_argument("directory")
    parser.add_argument("--generations", default="1,5,10,19",
                        help="generations drawn as Figs. 5-8 (comma-separated, 1-based)")
    args = parser.parse_args()
    path = os.path.join(args.directory, "result.json")
    try:
        with open(path) as f:
            result = json.load(f)
    except (OSError, ValueError) as error:
        sys.exit(f"figures.py: cannot read {path}: {error}")
    fig2(result, args.directory)
    for number, k in enumerate(int(x) for x in args.generations.split(",") if x.strip()):
        fig_generation(result, args.directory, k, 5 + number)
    fig9(result, args.directory)
    if result.get("best", {}).get("nodes"):
        fig10(result, args.directory)


if __name__ == "__main__":
    main()
