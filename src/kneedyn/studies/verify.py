"""``kneedyn verify``: Newmark against the independent reference, convergence order, energy.

For each case the Newmark run (the paper's protocol: until -6 deg, the turning point or t_end)
is compared, on its own time grid, with the minimal-coordinate reference
(:mod:`kneedyn.solve.reference`); the observed order comes from runs at dt, dt/2 and dt/4; the
energy error is max |W_ext - KE - U_lig - U_grav - E_damp| / max |W_ext| of the Newmark run (the
stored and dissipated energies the model has: gravity and damping when present).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InputError, KneedynError
from ..model.knee import KneeModel
from ..model.loads import Load, pulse
from ..paper_cases import EXPSINE, PAPER_SHAPES, RECT
from ..simulate import simulate
from ..solve.reference import simulate_reference
from ..solve.result import energy_accounted, ripple_mean


@dataclass(frozen=True)
class Tolerances:
    """Pass/fail limits of ``kneedyn verify``.

    The issue asked for 0.01 deg, 0.5 %, 1.8-2.2 and 1e-3. On the paper preset the eight cases
    reach at most 0.0017 deg, 0.049 % (N), 0.054 % (ligaments), orders 1.9995-2.0003 and an
    energy error of 2.7e-5, so every limit is tightened, keeping a margin of 3-4x for user
    models: 0.005 deg, 0.2 %, 1.9-2.1, 1e-4.
    """

    flexion_deg: float = 0.005  #: max |flexion_Newmark - flexion_reference| [deg]
    force_rel: float = 2e-3  #: max |dF| / peak F, contact and ligament forces
    order_min: float = 1.9
    order_max: float = 2.1
    energy_rel: float = 1e-4  #: max |W_ext - KE - U_lig - U_grav - E_damp| / max |W_ext|
    #: max |dF| / peak F for a model with a patella (docs/preset-patella.md, "Verification"): the
    #: tendon's slack transition, a kink in its damped force, is resolved to O(dt) (measured 1.05 %
    #: at dt = 1e-5 s, 0.46 % at 5e-6 s), and the trapezoidal rule's two-step multiplier ripple,
    #: which the patella's 50-300 Hz rocking feeds, stays on the tibiofemoral N (0.5 %)
    force_rel_patella: float = 2e-2
    #: max |t_Newmark - t_reference| [s] of a rigid-unilateral contact's lift-offs and impacts (the
    #: same sequence of them is required): impacts agree to 2e-6 s, lift-offs to 2e-5 s, where
    #: Newmark's N, a fixed-step value, crosses zero with the slope of N
    event_time_s: float = 5e-5


def _energy_change(t) -> np.ndarray:
    """The accounted energy's change since the first row [J]: a knee whose ligaments start
    strained (an imported one, lenhart2015-sagittal) stores energy at t = 0 that W_ext did not put in."""
    e = energy_accounted(t)
    return e - e[0]


def verify_cases(quick: bool = False, model: KneeModel | None = None) -> list[tuple[str, Load, float]]:
    """The fixed case set, (name, load, t_end [s]): both shapes, 60 and 180 N, 0.05 and 0.15 s of
    the external force (quick: two cases). A model with a patella is driven by its quadriceps
    instead: exp-sine 400 N 0.1 s and rect 300 N 0.05 s, to 0.1 s (quick: the first)."""
    if model is not None and model.patella is not None:
        grid = [(EXPSINE, 400.0, 0.1)] if quick else [(EXPSINE, 400.0, 0.1), (RECT, 300.0, 0.05)]
        return [(f"quadriceps {shape} {amp:g} N {dur:g} s", pulse(shape, amp, dur), 0.1) for shape, amp, dur in grid]
    grid = [(RECT, 60.0, 0.05), (EXPSINE, 180.0, 0.15)] if quick else [
        (shape, amp, dur) for shape in PAPER_SHAPES for amp in (60.0, 180.0) for dur in (0.05, 0.15)]
    return [(f"{shape} {amp:g} N {dur:g} s", pulse(shape, amp, dur), 0.6) for shape, amp, dur in grid]


def _drive(model: KneeModel, load: Load) -> dict:
    """The load as the external force, or, for a model with a patella, as its quadriceps."""
    if model.patella is not None:
        return {"loads": (model.quadriceps(load),)}
    return {"force": load}


def _run(model: KneeModel, load: Load, dt: float, t_end: float, solver: dict | None = None):
    return simulate(model, **_drive(model, load), t_end=t_end, dt=dt, stop_at_turning_point=True, throw=False,
                    **(solver or {}))


def observed_order(model: KneeModel, load: Load, dt: float, t_end: float, solver: dict | None = None) -> float:
    """log2 of the ratio of successive flexion differences from dt, dt/2, dt/4."""
    tabs = [_run(model, load, dt / 2**k, t_end, solver).table for k in range(3)]
    span = min(t["time"].iloc[-1] for t in tabs)
    grid = np.arange(int(math.floor(span / dt + 1e-9)) + 1)
    flex = [t["flexion"].to_numpy()[grid * 2**k] for k, t in enumerate(tabs)]
    e1 = np.abs(flex[0] - flex[1]).max()
    e2 = np.abs(flex[1] - flex[2]).max()
    return math.log2(e1 / e2) if e2 > 0 else float("nan")


def verify_case(model: KneeModel, name: str, load: Load, dt: float | None = None, t_end: float = 0.6,
                solver: dict | None = None) -> dict:
    """One case against the reference; ``solver``: simulate's integrator and rho_inf (default: the
    model's). Under a damped integrator (generalized-alpha) the multipliers are compared raw."""
    dt = dt or model.recommended_dt or 1e-4
    w0 = time.perf_counter()
    nm = _run(model, load, dt, t_end, solver)
    w1 = time.perf_counter()
    t = nm.table
    ref_result = simulate_reference(model, **_drive(model, load), t_eval=t["time"].to_numpy())
    ref = ref_result.table
    nm_ref_events = ref_result.metadata.get("contact_events", [])
    w2 = time.perf_counter()
    ligs = [f"F_{n}" for n in nm.ligament_names] + (["F_PT"] if "F_PT" in t else [])
    dflex = float(np.abs(t["flexion"] - ref["flexion"]).max())
    # forces are compared away from the rows at a jump of the load, where Newmark records the state
    # of the mean of the one-sided limits (its velocity off by dt dF / 4m for that row alone)
    time_s = t["time"].to_numpy()
    keep = np.ones(len(t), dtype=bool)
    for b in load.breakpoints():
        if abs(float(load(b - 1e-9)) - float(load(b + 1e-9))) > 0.0:
            keep &= np.abs(time_s - b) > 0.5 * dt
    contacts = ["N"] + (["N_pf"] if "N_pf" in t else [])  # the patellofemoral contact too
    events = nm.metadata.get("contact_events", [])
    raw = nm.metadata["solver"].get("integrator") == "generalized-alpha"  # no ripple to average out
    if events:
        # a rigid-unilateral knee: under the paper's rule N is compared after the trapezoidal rule's
        # period-2 ripple, which each impact that ends in contact excites, is averaged out,
        # (N_k-1 + 2 N_k + N_k+1)/4, away from the rows next to an event, where N jumps (docs/model.md)
        if not raw:
            t = t.assign(N=ripple_mean(t["N"].to_numpy()))
        for x in events:
            keep &= np.abs(time_s - x["time_s"]) > 2.5 * dt
        keep[[0, -1]] = False
    t, ref = t[keep], ref[keep]
    dNs = {c: float(np.abs(t[c] - ref[c]).max()) for c in contacts}
    rel = {c: dNs[c] / float(ref[c].abs().max()) for c in contacts}
    worst = max(rel, key=rel.get)
    dN = dNs[worst]
    dlig = {c: float(np.abs(t[c] - ref[c]).max()) for c in ligs}
    peak_lig = max(float(ref[c].abs().max()) for c in ligs) if ligs else 1.0
    w_ext = t["W_ext"].abs().max()
    return {
        "case": name,
        "dt_s": dt,
        "status": nm.metadata["status"],
        "t_end_s": float(t["time"].iloc[-1]),
        "d_flexion_deg": dflex,
        "d_xc_mm": float(np.abs(t["xc"] - ref["xc"]).max() * 1e3),
        "d_xpc_mm": float(np.abs(t["xpc"] - ref["xpc"]).max() * 1e3),
        "d_N_N": dN,
        "d_N_rel": rel[worst],
        "worst_contact": worst,
        "events": len(events),
        "d_event_time_s": _event_time_difference(events, nm_ref_events),
        "d_Flig_N": max(dlig.values()) if dlig else 0.0,
        "d_Flig_rel": (max(dlig.values()) / peak_lig) if dlig else 0.0,
        "worst_ligament": max(dlig, key=dlig.get)[2:] if dlig else "",
        "order": observed_order(model, load, dt, t_end, solver),
        "integrator": nm.metadata["solver"].get("integrator", "newmark"),
        "multipliers": "raw" if raw else ("3-point mean after events" if events else "raw"),
        "energy_rel": float(np.abs(t["W_ext"] - _energy_change(t)).max() / w_ext) if w_ext > 0 else 0.0,
        "wall_newmark_s": w1 - w0,
        "wall_reference_s": w2 - w1,
    }


def _event_time_difference(a: list[dict], b: list[dict]) -> float:
    """The largest difference [s] between the times of the same events of two runs (inf when
    their sequences of kinds differ; 0 without events)."""
    if [x["kind"] for x in a] != [x["kind"] for x in b]:
        return math.inf
    return max((abs(x["time_s"] - y["time_s"]) for x, y in zip(a, b)), default=0.0)


def check(row: dict, tol: Tolerances, patella: bool = False) -> dict[str, bool]:
    force = tol.force_rel_patella if patella else tol.force_rel
    return {
        "d_event_time_s": row.get("d_event_time_s", 0.0) <= tol.event_time_s,
        "d_flexion_deg": row["d_flexion_deg"] <= tol.flexion_deg,
        "d_N_rel": row["d_N_rel"] <= force,
        "d_Flig_rel": row["d_Flig_rel"] <= force,
        "order": tol.order_min <= row["order"] <= tol.order_max,
        "energy_rel": row["energy_rel"] <= tol.energy_rel,
    }


def run_verify(model: KneeModel, quick: bool = False, tol: Tolerances = Tolerances(), progress=None,
               solver: dict | None = None) -> dict:
    """Every case, its figures and its pass/fail checks; ``solver``: simulate's integrator and
    rho_inf for every run (default: the model's)."""
    from ..model.contact import ContactLaw

    if model.contact.law not in (ContactLaw.RIGID, ContactLaw.RIGID_UNILATERAL):  # the tibiofemoral contact
        raise InputError("model", f"kneedyn verify's cases and tolerances are those of the rigid contacts; this model's "
                         f"contact is {model.contact.law.key}, whose impacts a fixed step cannot resolve to 0.2 % of the "
                         "force: compare it with kneedyn.solve.reference.simulate_reference (body coordinates, impacts as "
                         "events), as tests/integration/test_contact.py does.")
    rows = []
    for name, load, t_end in verify_cases(quick, model):
        try:
            row = verify_case(model, name, load, t_end=t_end, solver=solver)
        except KneedynError as exc:  # a case that cannot be compared fails, the others still run
            row = {"case": name, "status": "ERROR", "error": str(exc), "t_end_s": 0.0, "d_flexion_deg": math.inf,
                   "events": 0, "d_event_time_s": math.inf,
                   "d_xc_mm": math.inf, "d_xpc_mm": math.inf, "d_N_N": math.inf, "d_N_rel": math.inf, "d_Flig_N": math.inf,
                   "d_Flig_rel": math.inf, "worst_ligament": "", "order": math.nan, "energy_rel": math.inf,
                   "wall_newmark_s": 0.0, "wall_reference_s": 0.0}
        row["checks"] = check(row, tol, patella=model.patella is not None)
        row["passed"] = all(row["checks"].values())
        rows.append(row)
        if progress is not None:
            progress(row)
    return {"model": model.name, "quick": quick, "tolerances": asdict(tol),
            "force_rel_used": tol.force_rel_patella if model.patella is not None else tol.force_rel, "cases": rows,
            "passed": all(r["passed"] for r in rows)}
