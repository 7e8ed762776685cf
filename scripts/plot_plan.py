#!/usr/bin/python3
"""Draws a plan written by `tensegrity plan`: the support triangles on the ground (numbered in
step order, 0 the start), the CoM path, and the straight line from the start to the goal; with a
`tensegrity simulate --plan` result also the simulated CoM path and each step's simulated CoM,
marked where a step did not land on its planned face.

usage: scripts/plot_plan.py plan.json plan.png [simulation.json]
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402


def main(argv):
    if len(argv) not in (3, 4):
        sys.exit(__doc__)
    with open(argv[1]) as f:
        plan = json.load(f)
    fig, ax = plt.subplots(figsize=(8, 6))
    prints = [(plan["start"]["footprint"], None)]
    prints += [(s["footprint"], s["to"]) for s in plan["steps"]]
    start_closed = plan["steps"][0]["from"] == "closed" if plan["steps"] else True
    for k, (tri, kind) in enumerate(prints):
        closed = start_closed if kind is None else kind == "closed"
        ax.add_patch(Polygon(tri, closed=True, facecolor="tab:blue" if closed else "tab:orange",
                             alpha=0.35, edgecolor="k", linewidth=0.6))
        cx = sum(p[0] for p in tri) / 3
        cy = sum(p[1] for p in tri) / 3
        ax.text(cx, cy, str(k), ha="center", va="center", fontsize=6)
    path = plan["com_path"]
    ax.plot([p[0] for p in path], [p[1] for p in path], "r.-", linewidth=1, markersize=3,
            label="CoM path")
    title_extra = ""
    if len(argv) == 4:
        with open(argv[3]) as f:
            sim = json.load(f)["plan_simulation"]
        xs = [p["com"][0] for p in sim["com_path"] if p["com"]]
        ys = [p["com"][1] for p in sim["com_path"] if p["com"]]
        ax.plot(xs, ys, "b-", linewidth=0.8, label="simulated CoM path (MuJoCo)")
        for k, s in enumerate(sim["steps"]):
            if s["simulated_com"] is None:
                continue
            ax.plot(*s["simulated_com"], "bo" if s["landed_as_planned"] else "kx", markersize=3,
                    label="simulated CoM at rest" if k == 0 else None)
        title_extra = (f"\nsimulated: {sim['landed_as_planned']}/{sim['planned_steps']} steps as "
                       f"planned, final error {sim['final_error_m'] or float('nan'):.3f} m")
    start, goal = plan["start"]["com"], plan["goal"]
    ax.plot([start[0], goal[0]], [start[1], goal[1]], "k--", linewidth=0.8, label="straight line")
    ax.add_patch(Circle(goal, plan["tolerance"], fill=False, edgecolor="g", label="goal tolerance"))
    ax.plot(*goal, "g*", markersize=10, label="goal")
    ax.plot([], [], "s", color="tab:blue", alpha=0.35, label="closed face")
    ax.plot([], [], "s", color="tab:orange", alpha=0.35, label="open face")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{plan['model']}: {plan['num_steps']} steps to ({goal[0]:g}, {goal[1]:g}) m, "
                 f"final error {plan['final_error'] or float('nan'):.3f} m" + title_extra)
    ax.legend(loc="best", fontsize=7)
    ax.autoscale_view()
    fig.tight_layout()
    fig.savefig(argv[2], dpi=150)


if __name__ == "__main__":
    main(sys.argv)
