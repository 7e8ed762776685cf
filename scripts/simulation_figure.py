#!/usr/bin/python3
"""Figures of a simulated step from `tensegrity simulate --out sim.json`.

Writes PREFIX.png: side-view snapshots (rods thick, cables thin, ground line), the centre of mass's
ground path over the support face and the rest face, and the node heights over time with the ramp,
tipping and rest times marked; and, when Pillow is present, PREFIX.gif: the side view animated.

Usage: scripts/simulation_figure.py sim.json [--out PREFIX] [--snapshots N] [--no-gif]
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
    print("simulation_figure.py: matplotlib is missing (apt-get install python3-matplotlib)",
          file=sys.stderr)
    sys.exit(4)


def side_axes(sim):
    """Horizontal axis of the side view: the direction the centre of mass travelled (x if none)."""
    first = sim["samples"][0]["center_of_mass"]
    last = sim["samples"][-1]["center_of_mass"]
    dx, dy = last[0] - first[0], last[1] - first[1]
    norm = math.hypot(dx, dy)
    if norm < 1e-6:
        return (1.0, 0.0)
    return (dx / norm, dy / norm)


def draw_side(ax, sample, sim, direction, limits, title=None):
    nodes = sample["nodes"]
    u = [p[0] * direction[0] + p[1] * direction[1] for p in nodes]
    z = [p[2] for p in nodes]
    for a, b in sim["cables"]:
        ax.plot([u[a], u[b]], [z[a], z[b]], color="tab:blue", lw=0.6, alpha=0.7)
    for a, b in sim["rods"]:
        ax.plot([u[a], u[b]], [z[a], z[b]], color="0.15", lw=2.5, solid_capstyle="round")
    com = sample["center_of_mass"]
    cu = com[0] * direction[0] + com[1] * direction[1]
    ax.plot([cu], [com[2]], "o", color="tab:red", ms=4)
    ax.axhline(0.0, color="0.5", lw=1)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)


def view_limits(sim, direction):
    us, zs = [], []
    for s in sim["samples"]:
        for p in s["nodes"]:
            us.append(p[0] * direction[0] + p[1] * direction[1])
            zs.append(p[2])
    pad = 0.05
    return ((min(us) - pad, max(us) + pad), (-0.02, max(zs) + pad))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sim_json")
    parser.add_argument("--out", help="output prefix (default: the input without .json)")
    parser.add_argument("--snapshots", type=int, default=5)
    parser.add_argument("--no-gif", action="store_true")
    args = parser.parse_args()
    try:
        with open(args.sim_json) as f:
            document = json.load(f)
        sim = document["simulation"]
        samples = sim["samples"]
        if not samples:
            raise ValueError("no samples")
    except (OSError, ValueError, KeyError) as e:
        print(f"simulation_figure.py: {args.sim_json}: {e}", file=sys.stderr)
        return 2
    prefix = args.out or (args.sim_json[:-5] if args.sim_json.endswith(".json") else args.sim_json)
    direction = side_axes(sim)
    limits = view_limits(sim, direction)
    times = [s["t"] for s in samples]

    n = max(2, args.snapshots)
    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, n, height_ratios=[1, 1.3])
    for k in range(n):
        index = round(k * (len(samples) - 1) / (n - 1))
        ax = fig.add_subplot(grid[0, k])
        draw_side(ax, samples[index], sim, direction, limits, f"t = {samples[index]['t']:.2f} s")

    # The centre of mass's ground path over the support face and the rest face.
    ax = fig.add_subplot(grid[1, : n // 2])
    first, last = samples[0]["nodes"], samples[-1]["nodes"]
    support = sim["support_nodes"]
    tri = support + support[:1]
    ax.fill([first[i][0] for i in tri], [first[i][1] for i in tri], color="tab:green", alpha=0.2,
            label="support face at the start")
    if sim.get("rest_face_nodes"):
        rest = sim["rest_face_nodes"] + sim["rest_face_nodes"][:1]
        ax.fill([last[i][0] for i in rest], [last[i][1] for i in rest], color="tab:orange",
                alpha=0.25, label="rest face at the end")
    if sim.get("tipping_edge"):
        a, b = sim["tipping_edge"]
        ax.plot([first[a][0], first[b][0]], [first[a][1], first[b][1]], color="tab:red", lw=2,
                label=f"tipping edge n{a}-n{b}")
    ax.plot([s["center_of_mass"][0] for s in samples], [s["center_of_mass"][1] for s in samples],
            color="k", lw=1.2, label="centre of mass (ground projection)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("centre-of-mass ground path", fontsize=9)

    # Node heights over time.
    ax = fig.add_subplot(grid[1, n // 2 :])
    count = len(samples[0]["nodes"])
    for i in range(count):
        ax.plot(times, [s["nodes"][i][2] for s in samples], lw=1,
                color="tab:green" if i in support else "0.6")
    options = document.get("options", {})
    ramp = options.get("ramp_time", options.get("ramp_time_s"))  # "_s": files before simulate/json.h
    if ramp:
        ax.axvline(ramp, color="tab:blue", ls="--", lw=1, label="ramp end")
    if sim.get("tipping_time_s") is not None:
        ax.axvline(sim["tipping_time_s"], color="tab:red", ls="--", lw=1, label="tipping")
    if sim.get("rest_time_s") is not None:
        ax.axvline(sim["rest_time_s"], color="k", ls=":", lw=1, label="at rest")
    ax.set_xlabel("time from the ramp start (s)")
    ax.set_ylabel("node height (m)")
    ax.legend(fontsize=7, loc="best")
    ax.set_title("node heights (support face's nodes green)", fontsize=9)

    outcome = (f"tipped over n{sim['tipping_edge'][0]}-n{sim['tipping_edge'][1]}"
               if sim.get("tipped") else "did not tip")
    fig.suptitle(f"{sim['termination']}: {outcome}; rest face {sim.get('rest_face_nodes')}", fontsize=10)
    fig.tight_layout()
    fig.savefig(prefix + ".png", dpi=120)
    plt.close(fig)
    print(f"wrote {prefix}.png")

    if args.no_gif:
        return 0
    try:
        from matplotlib.animation import FuncAnimation, PillowWriter
        import PIL  # noqa: F401
    except ImportError:
        print("simulation_figure.py: Pillow missing: no GIF (apt-get install python3-pil)",
              file=sys.stderr)
        return 0
    fig, ax = plt.subplots(figsize=(5, 4))
    stride = max(1, len(samples) // 80)
    frames = samples[::stride]

    def update(k):
        ax.clear()
        draw_side(ax, frames[k], sim, direction, limits, f"t = {frames[k]['t']:.2f} s")

    animation = FuncAnimation(fig, update, frames=len(frames))
    animation.save(prefix + ".gif", writer=PillowWriter(fps=20))
    plt.close(fig)
    print(f"wrote {prefix}.gif")
    return 0


if __name__ == "__main__":
    sys.exit(main())
