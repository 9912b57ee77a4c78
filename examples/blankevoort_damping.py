"""The tibia's rocking with and without ligament damping (preset moeinzadeh1983-blankevoort).

    .venv/bin/python examples/blankevoort_damping.py [--out docs/figures/blankevoort-damping.png]

Runs the paper's exp-sine 60 N 0.05 s case to the turning point with the preset's damping and
with the damping set to zero, prints the rocking amplitude (peak-to-peak of the tibial contact
abscissa x'_c over the last 0.1 s before the turn), the turning points and peak forces, and
draws x'_c and the AC force against time for both.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

import kneedyn


def run(model):
    r = kneedyn.simulate(model, force=kneedyn.ExpSinePulse(60.0, 0.05), t_end=0.6, stop_at_turning_point=True)
    t = r.table
    turn = r.metadata["turning_point"]["time"]
    window = (t["time"] > turn - 0.1) & (t["time"] <= turn)
    return r, float(np.ptp(t.loc[window, "xpc"]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("docs/figures/blankevoort-damping.png"))
    args = ap.parse_args()
    damped = kneedyn.load_preset("moeinzadeh1983-blankevoort")
    undamped = damped.replace(ligaments=tuple(dataclasses.replace(l, damping=0.0) for l in damped.ligaments))
    runs = {"damped (c = 3 ms x k)": run(damped), "undamped": run(undamped)}
    for name, (r, amp) in runs.items():
        s, tp = r.summary(), r.metadata["turning_point"]
        print(f"{name:22s} rocking p-p x'c {amp * 1e3:6.3f} mm; turns at {tp['time']:.4f} s, {tp['flexion']:.2f} deg; "
              f"peak N {s['peak_N']:.1f} N, AC {s['peak_F_AC']:.1f} N, PC {s['peak_F_PC']:.1f} N, "
              f"E_damp {r.table['E_damp'].iloc[-1]:.4f} J of W_ext {r.table['W_ext'].iloc[-1]:.4f} J")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True, constrained_layout=True)
    for (name, (r, amp)), color in zip(runs.items(), ("#1b6ca8", "#c0392b")):
        t = r.table
        axes[0].plot(t["time"], t["xpc"] * 1e3, color=color, lw=1.2, label=f"{name}: rocking p-p {amp * 1e3:.2f} mm")
        axes[1].plot(t["time"], t["F_AC"], color=color, lw=1.2, label=name)
    axes[0].set_ylabel("tibial contact point x'c [mm]")
    axes[1].set_ylabel("AC force [N]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(frameon=False, fontsize=8)
    axes[1].legend(frameon=False, fontsize=8)
    fig.suptitle("Exp-sine 60 N, 0.05 s, moeinzadeh1983-blankevoort, to the turning point", fontsize=10, x=0.01, ha="left")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
