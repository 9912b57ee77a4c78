"""The same loads on knees that differ only in their tibiofemoral contact law: the paper's
bilateral rigid contact, the rigid-unilateral one and a compliant one, side by side.

:func:`contact_comparison` runs each model on each load and reports, per run, the turning point,
the peak contact and anterior cruciate forces, the least N (negative: the bilateral contact
pulled), and the lift-offs: how many, the longest spell apart and the widest gap.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from ..model.knee import KneeModel
from ..model.loads import Load
from ..simulate import simulate

#: a compliant contact is apart where its gap exceeds this [m] (the start touches to round-off)
APART_GAP = 1e-9


def spells_apart(res) -> tuple[int, float, float]:
    """(lift-offs, the longest spell apart [s], the widest gap [m]) of a run's tibiofemoral contact:
    a rigid-unilateral one's from its events, a compliant one's from the rows where its gap
    exceeds :data:`APART_GAP`; none for the bilateral contact."""
    t = res.table
    if "gap" not in t:
        return 0, 0.0, 0.0
    widest = float(max(t["gap"].max(), 0.0))
    sep = res.metadata.get("separations", {}).get("tibiofemoral")
    if sep is not None:
        return sep["lift_offs"], sep["longest_apart_s"], widest
    apart = (t["gap"] > APART_GAP).to_numpy().astype(np.int8)
    edges = np.diff(np.concatenate(([0], apart, [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    time = t["time"].to_numpy()
    dt = float(time[1] - time[0]) if time.size > 1 else 0.0
    longest = max(((time[min(e, time.size - 1)] - time[s] + (dt if e >= time.size else 0.0)) for s, e in zip(starts, ends)),
                  default=0.0)
    return int(starts.size), float(longest), widest


def contact_comparison(models: Sequence[KneeModel], loads: Sequence[tuple[str, Load]], t_end: float = 0.6,
                       **simulate_keywords) -> tuple[pd.DataFrame, dict]:
    """Each model on each (name, load) as the external force, to the turning point (or the -6 deg
    limit, or t_end [s]). Returns the table of outputs (one row per run; units in the column
    names) and the results by (load name, the model's position in ``models``)."""
    rows, results = [], {}
    for lname, load in loads:
        for j, m in enumerate(models):
            res = simulate(m, load, t_end=t_end, stop_at_turning_point=True, throw=False, **simulate_keywords)
            t = res.table
            turn = res.metadata.get("turning_point") or {}
            lifts, longest, widest = spells_apart(res)
            rows.append({
                "load": lname, "model": m.name, "contact": m.contact.law.key, "status": res.metadata["status"],
                "turning_time_s": turn.get("time", np.nan), "turning_flexion_deg": turn.get("flexion", np.nan),
                "peak_N_N": float(t["N"].max()), "t_peak_N_s": float(t["time"][t["N"].idxmax()]),
                "min_N_N": float(t["N"].min()), "peak_F_AC_N": float(t["F_AC"].max()) if "F_AC" in t else np.nan,
                "lift_offs": lifts, "longest_apart_ms": 1e3 * longest, "widest_gap_mm": 1e3 * widest,
                "impacts": len([e for e in res.metadata.get("contact_events", []) if e["kind"] != "lift-off"]),
            })
            results[(lname, j)] = res
    return pd.DataFrame(rows), results

