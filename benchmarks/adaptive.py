"""Adaptive against fixed steps on the paper's cases (issue 14): prints figures, asserts nothing.

    .venv/bin/python benchmarks/adaptive.py          # also part of benchmarks/run.py (make bench)

Each case runs to the turning point or the -6 deg limit, as the paper's; the last one is the
compliant knee (``moeinzadeh1983-compliant``), also with fixed steps of 2e-5 s. For the fixed steps
(dt = 1e-4 s, the paper's) and the error-controlled ones (the default tol): the steps (and the
rejected ones), the Newton iterations, the median wall time of the kernel (``integrate``) and
of ``simulate`` (table and checks included), and the largest differences from the reference at
the run's own rows: flexion [deg], N and the ligament forces (of the largest ligament's peak,
as ``kneedyn verify``), and of the peak N.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import kneedyn
from kneedyn.simulate import SolverSettings, integrate
from kneedyn.solve.adaptive import DEFAULT_TOL
from kneedyn.solve.reference import simulate_reference

CASES = {
    "rect 60 N 0.05 s": kneedyn.RectangularPulse(60.0, 0.05),
    "rect 60 N 0.15 s": kneedyn.RectangularPulse(60.0, 0.15),
    "exp-sine 60 N 0.05 s": kneedyn.ExpSinePulse(60.0, 0.05),
    "rect 180 N 0.05 s": kneedyn.RectangularPulse(180.0, 0.05),
}


def _median(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


#: the compliant knee (Flores contact), where fixed steps of 1e-4 s lose accuracy in the impacts
COMPLIANT = {"compliant rect 180 N": kneedyn.RectangularPulse(180.0, 0.05)}


def adaptive_figures(repeat: int = 20) -> list[dict]:
    rows = []
    paper = [("moeinzadeh1983", name, load, how, kw) for name, load in CASES.items()
             for how, kw in (("fixed 1e-4 s", {}), (f"adaptive tol {DEFAULT_TOL:g}", {"adaptive": True}))]
    compliant = [("moeinzadeh1983-compliant", name, load, how, kw) for name, load in COMPLIANT.items()
                 for how, kw in (("fixed 1e-4 s", {}), ("fixed 2e-5 s", {"dt": 2e-5}),
                                 (f"adaptive tol {DEFAULT_TOL:g}", {"adaptive": True}))]
    for preset, name, load, how, kw in paper + compliant:
        model = kneedyn.load_preset(preset)
        settings = SolverSettings(t_end=0.6, stop_at_turning_point=True, **kw)
        run = lambda: kneedyn.simulate(model, force=load, t_end=0.6, stop_at_turning_point=True, **kw)  # noqa: E731
        r = run()  # warm-up
        k_ms = _median(lambda: integrate(model, load, settings=settings), repeat) * 1e3
        s_ms = _median(run, repeat) * 1e3
        t = r.table
        ref = simulate_reference(model, force=load, t_eval=t["time"].to_numpy()).table
        ligs = [f"F_{n}" for n in r.ligament_names]
        peak_lig = max(float(ref[c].abs().max()) for c in ligs)
        st = r.metadata["solver"].get("adaptive", {}).get("steps", {})
        rows.append({
            "case": name, "steps": how, "accepted": r.metadata["steps"], "rejected": st.get("rejected", 0),
            "iterations": int(t["iterations"].sum()) + st.get("rejected_iterations", 0),
            "kernel_ms": k_ms, "simulate_ms": s_ms,
            "d_flexion_deg": float(np.abs(t["flexion"] - ref["flexion"]).max()),
            "d_N_rel": float(np.abs(t["N"] - ref["N"]).max() / ref["N"].abs().max()),
            "d_Flig_rel": max(float(np.abs(t[c] - ref[c]).max()) for c in ligs) / peak_lig,
            "d_peak_N_rel": abs(float(t["N"].max()) - float(ref["N"].max())) / float(ref["N"].max()),
        })
    print("adaptive vs fixed steps, paper cases to the turning point or -6 deg (median of "
          f"{repeat} runs each; differences from the reference at the run's rows):")
    print(f"  {'case':22s} {'steps':22s} {'accepted':>8s} {'rejected':>8s} {'Newton it':>9s} {'kernel ms':>9s} "
          f"{'simulate ms':>11s} {'dflex deg':>9s} {'dN %':>6s} {'dFlig %':>7s} {'dpeakN %':>8s}")
    for x in rows:
        print(f"  {x['case']:22s} {x['steps']:22s} {x['accepted']:8d} {x['rejected']:8d} {x['iterations']:9d} "
              f"{x['kernel_ms']:9.2f} {x['simulate_ms']:11.2f} {x['d_flexion_deg']:9.4f} {100 * x['d_N_rel']:6.3f} "
              f"{100 * x['d_Flig_rel']:7.3f} {100 * x['d_peak_N_rel']:8.3f}")
    for a, b in zip(rows[:8:2], rows[1:8:2]):
        print(f"  {a['case']}: adaptive/fixed time, kernel {b['kernel_ms'] / a['kernel_ms']:.2f}, "
              f"simulate {b['simulate_ms'] / a['simulate_ms']:.2f}")
    return rows


if __name__ == "__main__":
    adaptive_figures()
