"""Plans a four-throw wound with `needle_planner` and plots the tip paths (top and side views).

    python planner-py/examples/four_throw.py [OUT.png]

Writes `four_throw.png` (or OUT.png). Nothing here is dVRK-specific: the wound is given in a
world frame with the tissue surface at z = 0 (outward normal +z), SI units.
"""

import sys

import numpy as np

import needle_planner as npl

# A 15.5 mm wound curved on a 25 mm radius (it starts along +y), 3 mm deep and 2 mm wide, closed
# with four throws 5 mm apart; the first bite enters 5 mm left of the wound and exits 5 mm right
# of it, and the others turn with the wound's tangent.
radius = 0.025
phi = np.linspace(0.0, 0.0155 / radius, 7)
spline = np.column_stack([radius * (1 - np.cos(phi)), radius * np.sin(phi), np.zeros_like(phi)])
wound = {
    "spline": spline,
    "depth": 0.003,
    "width": 0.002,
    "pitch": 0.005,
    "entry": {"position": [-0.005, 0.0, 0.0], "tangent": [0.0, 0.0, -1.0], "plane_normal": [0.0, -1.0, 0.0]},
    "exit": {"position": [0.005, 0.0, 0.0], "tangent": [0.0, 0.0, 1.0], "plane_normal": [0.0, -1.0, 0.0]},
}

plan = npl.plan_wound(wound, settings={"steps": 30})
print(plan)
for i, throw in enumerate(plan.throws):
    worst = max(throw.verify().values())
    print(f"throw {i}: {throw.steps} steps, path {throw.trajectory_length * 1e3:.1f} mm, "
          f"{throw.stats['iterations']} SCP iterations, {throw.stats['solve_time'] * 1e3:.0f} ms, "
          f"worst violation {worst:.1e}")
print(f"needle: {plan.needle['length'] * 1e3:.0f} mm, {plan.needle['arc_fraction']} circle "
      f"({plan.throws[0].needle_reason})")

import matplotlib  # noqa: E402  (only the plot needs it)

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, (top, side) = plt.subplots(1, 2, figsize=(10, 4.2))
mm = 1e3
top.plot(spline[:, 0] * mm, spline[:, 1] * mm, "k-", lw=3, alpha=0.35, label="wound")
for i, throw in enumerate(plan.throws):
    p = throw.positions * mm
    top.plot(p[:, 0], p[:, 1], "-", lw=2, label=f"throw {i + 1}")
    top.plot(p[0, 0], p[0, 1], "go", ms=4)
    top.plot(p[-1, 0], p[-1, 1], "rs", ms=4)
    side.plot(p[:, 0], p[:, 2], "-", lw=2)
side.axhline(0.0, color="k", lw=1)
side.axhspan(-wound["depth"] * mm, 0.0, xmin=0.45, xmax=0.55, color="k", alpha=0.15)
top.set(xlabel="x (mm)", ylabel="y (mm)", title="top view: tip paths along the wound", aspect="equal")
side.set(xlabel="x (mm)", ylabel="z (mm)", title="side view (tissue surface z = 0)", aspect="equal")
top.legend(loc="upper left", fontsize=8)
fig.suptitle(f"needle_planner: {len(plan.throws)} throws, "
             f"{plan.needle['length'] * mm:.0f} mm {plan.needle['arc_fraction']} circle needle")
fig.tight_layout()
out = sys.argv[1] if len(sys.argv) > 1 else "four_throw.png"
fig.savefig(out, dpi=110)
print(f"wrote {out}")
