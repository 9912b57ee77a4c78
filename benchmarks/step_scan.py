"""Fixed steps against the reference on the paper's cases: steps, Newton iterations, accuracy.
Prints figures, asserts nothing (docs/performance.md quotes them).

    .venv/bin/python benchmarks/step_scan.py
"""

from __future__ import annotations

import numpy as np

import kneedyn
from kneedyn.model.loads import pulse
from kneedyn.solve.reference import simulate_reference

CASES = [("rect", 60.0, 0.05), ("rect", 60.0, 0.15), ("expsine", 60.0, 0.05), ("rect", 180.0, 0.05)]


def main() -> None:
    model = kneedyn.load_preset("moeinzadeh1983")
    print("case, dt [s], steps, Newton iterations, max |d flexion| [deg], worst peak-force difference (ligaments, N)")
    for shape, amp, dur in CASES:
        load = pulse(shape, amp, dur)
        ref = None
        for dt in (1e-4, 2e-4, 3e-4, 4e-4, 6e-4):
            res = kneedyn.simulate(model, load, t_end=0.6, dt=dt, stop_at_turning_point=True, throw=False)
            t = res.table
            if ref is None:  # the reference on a fine grid past the first run's end
                grid = np.arange(0.0, t["time"].iloc[-1] + 0.01, 1e-5)
                ref = simulate_reference(model, load, t_eval=grid, t_end=grid[-1]).table
            flex = np.interp(t["time"], ref["time"], ref["flexion"])
            within = ref["time"] <= t["time"].iloc[-1]
            peak = max(abs(t[c].max() - ref[c][within].max()) / ref[c][within].abs().max()
                       for c in ("F_MC", "F_LC", "F_AC", "F_PC", "N") if ref[c][within].abs().max() > 0)
            print(f"{shape} {amp:g} N {dur:g} s, {dt:g}, {len(t) - 1}, {res.metadata['newton_iterations']['total']}, "
                  f"{np.abs(t['flexion'] - flex).max():.4f}, {100 * peak:.2f} %")


if __name__ == "__main__":
    main()
