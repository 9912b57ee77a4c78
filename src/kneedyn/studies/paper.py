"""Reproduction of Moeinzadeh et al. (1983): every load case of Figs. 3-7 and the paper's
statements about its results, each checked against the simulation data.

Each case runs from the paper's starting configuration until 6 deg of hyperextension, the
turning point, or the end of the paper's time axis (0.6 s), as the paper does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from ..model.knee import KneeModel
from ..paper_cases import AMPLITUDES, DURATIONS, EXPSINE, PAPER_SHAPES, RECT, case_id, paper_cases  # noqa: F401 (re-exported)
from ..simulate import simulate
from ..solve.result import Result

T_AXIS_END = 0.6  #: s, the longest time axis of the paper's figures (Fig. 5c, 5d)
def run_cases(model: KneeModel, progress: Callable[[str], None] | None = None, dt: float = 1e-4) -> dict[str, Result]:
    out = {}
    for cid, load in paper_cases().items():
        out[cid] = simulate(model, force=load, t_end=T_AXIS_END, dt=dt, stop_flexion_deg=-6.0,
                            stop_at_turning_point=True, throw=False)
        if progress is not None:
            progress(cid)
    return out


# ------------------------------------------------------------------ statements


@dataclass
class Statement:
    """One claim of the paper, what kneedyn measured, and whether it holds."""

    claim: str
    where: str  #: where the paper says it
    measured: str
    verdict: bool | None  #: None: no verdict possible (information only)
    note: str = ""
    calibrated: bool = False  #: a value of the model was chosen to meet it: a target, not a prediction

    def __post_init__(self) -> None:
        if self.verdict is not None:
            self.verdict = bool(self.verdict)

    @property
    def verdict_text(self) -> str:
        if self.calibrated:
            return {True: "met (calibration target)", False: "missed (calibration target)", None: "information"}[self.verdict]
        return {True: "reproduced", False: "not reproduced", None: "information"}[self.verdict]


def tally(rows: list["Statement"]) -> str:
    """'k of n predictions reproduced; m of c calibration targets met' (targets are not predictions)."""
    pred = [r for r in rows if not r.calibrated and r.verdict is not None]
    cal = [r for r in rows if r.calibrated]
    text = f"{sum(1 for r in pred if r.verdict)} of {len(pred)} predictions reproduced"
    if cal:
        text += f"; {sum(1 for r in cal if r.verdict)} of {len(cal)} calibration targets met (the tibial mass was chosen for them)"
    return text


def extension_phase(t: pd.DataFrame) -> pd.DataFrame:
    """Rows from the start to the least flexion (the end of the extension)."""
    return t.iloc[: int(t["flexion"].to_numpy().argmin()) + 1]


def _turn_or_stop(r: Result) -> tuple[str, float]:
    tp = r.metadata.get("turning_point")
    if r.metadata["status"] == "TURNING_POINT" and tp:
        return "turns", tp["time"]
    if r.metadata["status"] == "FLEXION_LIMIT":
        return "reaches -6 deg", math.inf
    return r.metadata["status"].lower(), math.inf


def _fmt_turn(r: Result) -> str:
    kind, t = _turn_or_stop(r)
    if kind == "turns":
        return f"{t:.3f} s"
    return f"none ({kind} at {r.table['time'].iloc[-1]:.3f} s)"


def _turn_flexion(r: Result) -> float | None:
    """Flexion [deg] at the turning point; a case stopped at -6 deg ranks below every turn."""
    kind, _ = _turn_or_stop(r)
    if kind == "turns":
        return r.metadata["turning_point"]["flexion"]
    if kind == "reaches -6 deg":
        return -math.inf
    return None


def _fmt_turn_flexion(r: Result) -> str:
    kind, _ = _turn_or_stop(r)
    if kind == "turns":
        return f"{r.metadata['turning_point']['flexion']:.1f} deg"
    if kind == "reaches -6 deg":
        return "beyond -6 deg"
    return f"not yet ({r.table['flexion'].iloc[-1]:.1f} deg at {r.table['time'].iloc[-1]:.2f} s)"


def _ordered(times: list[float]) -> bool:
    """Non-decreasing, with 'never turns' (inf) allowed only at the end."""
    return all(a <= b for a, b in zip(times[:-1], times[1:])) and any(math.isfinite(x) for x in times)


def statements(model: KneeModel, results: dict[str, Result]) -> list[Statement]:
    rows: list[Statement] = []
    x0, y0, a = model.start_pose()
    got = (round(x0 * 100, 2), round(y0 * 100, 2), round(math.degrees(a), 2))
    rows.append(Statement(
        "Starting contact x_c = -4.2 cm, x'_c = 2.5 cm gives x0 = -20.16 cm, y0 = 17.49 cm, alpha = 234.79 deg",
        "p. 258", f"x0 = {x0 * 100:.3f} cm, y0 = {y0 * 100:.3f} cm, alpha = {math.degrees(a):.3f} deg",
        got == (-20.16, 17.49, 234.79)))

    fig3 = [case_id(RECT, 60.0, 0.05), case_id(EXPSINE, 60.0, 0.05)]
    elong = []
    ok = True
    for cid in fig3:
        ext = extension_phase(results[cid].table).iloc[-1]
        d = {n: ext[f"dL_{n}"] * 1e3 for n in ("AC", "LC", "MC", "PC") if f"dL_{n}" in ext}
        elong.append(f"{cid}: " + ", ".join(f"dL_{n} = {v:+.2f} mm" for n, v in d.items()))
        ok &= all(d.get(n, -1) > 0 for n in ("AC", "LC", "MC")) and d.get("PC", 1) < 0
    rows.append(Statement("During extension AC, LC and MC elongate while PC shortens", "p. 258, Fig. 3; summary 3",
                          "; ".join(elong) + " (at the end of extension)", ok))

    ratios = []
    for cid in fig3 + [case_id(RECT, 60.0, 0.15), case_id(RECT, 180.0, 0.05)]:
        s = results[cid].summary()
        ratios.append((cid, s.get("peak_F_AC", 0.0) / max(s.get("peak_F_LC", 0.0), s.get("peak_F_MC", 0.0), 1e-9)))
    rows.append(Statement("The AC force is substantially higher (here: at least 2x) than the LC and MC forces",
                          "p. 258, Fig. 3; summary 3",
                          "; ".join(f"{c}: peak AC / max(peak LC, peak MC) = {v:.1f}" for c, v in ratios),
                          all(v >= 2.0 for _, v in ratios)))

    comp = []
    for cid, r in results.items():
        s = r.summary()
        lig = max(s[k] for k in s if k.startswith("peak_F_"))
        comp.append((cid, s["peak_N"] / lig if lig > 0 else math.inf))
    lo = min(comp, key=lambda x: x[1])
    hi = max(comp, key=lambda x: x[1])
    rows.append(Statement("Contact and ligament forces are comparable in magnitude (here: peak N within 0.5-2x the largest ligament peak)",
                          "p. 259, Fig. 5",
                          f"peak N / largest ligament peak over all {len(comp)} cases: {lo[1]:.2f} ({lo[0]}) to {hi[1]:.2f} ({hi[0]})",
                          all(0.5 <= v <= 2.0 for _, v in comp)))

    fem = []
    ok = True
    for cid in fig3:
        ext = extension_phase(results[cid].table)
        rho = float(pd.Series(-ext["flexion"].to_numpy()).corr(pd.Series(ext["xc"].to_numpy()), method="spearman"))
        dx = np.diff(ext["xc"].to_numpy())
        frac = float((dx > 0).mean()) if dx.size else 0.0
        shift = (ext["xc"].iloc[-1] - ext["xc"].iloc[0]) * 1e3
        fem.append(f"{cid}: x_c moves {shift:+.2f} mm; rank correlation with extension {rho:.3f}; anterior in {frac:.0%} of the steps")
        ok &= shift > 0 and rho >= 0.9
    rows.append(Statement("The femoral contact point moves anteriorly (x_c increases) as flexion decreases (here: net shift > 0 "
                          "and rank correlation with the extension >= 0.9)", "p. 259-260, Fig. 6",
                          "; ".join(fem), ok,
                          "The trend is steady, the step-by-step motion is not: the tibia's anterior-posterior rocking "
                          "moves x_c back in some steps."))

    tib = []
    ok = True
    for cid in fig3:
        ext = extension_phase(results[cid].table)
        # slope in the paper's plot, whose flexion axis decreases left to right: dx'_c / d(-flexion)
        dflex = -np.diff(ext["flexion"].to_numpy())
        dx = np.diff(ext["xpc"].to_numpy())
        move = dflex > 1e-9
        slope = dx[move] / dflex[move]
        sign = np.sign(slope[np.abs(slope) > 1e-12])
        changes = int((np.diff(sign) != 0).sum()) if sign.size else 0
        last = slope[int(2 * slope.size / 3):]
        neg_last = float((last < 0).mean()) if last.size else 0.0
        tib.append(f"{cid}: slope changes sign {changes} times; negative (rolling) in {neg_last:.0%} of the last third")
        ok &= changes >= 1 and neg_last > 0.5
    rows.append(Statement("The tibial contact point's slope changes sign (rolling and sliding); toward the end of extension "
                          "negative slopes (rolling) predominate", "p. 260, Fig. 6", "; ".join(tib), ok))

    for shape in PAPER_SHAPES:
        for what, values, key in (("shorter pulses (60 N, t0 = 0.05, 0.10, 0.15 s)", DURATIONS, lambda v, s=shape: case_id(s, 60.0, v)),
                                  ("smaller amplitudes (0.05 s, A = 20 ... 180 N)", AMPLITUDES, lambda v, s=shape: case_id(s, v, 0.05))):
            rs = [results[key(v)] for v in values]
            times = [_turn_or_stop(r)[1] for r in rs]
            measured = ", ".join(_fmt_turn(r) for r in rs)
            in_time = _ordered(times)
            rows.append(Statement(f"{shape}: {what} reach the turning point sooner, read as earlier in time", "p. 259, Figs. 4-5",
                                  f"turning times {measured}", in_time,
                                  "" if in_time else "In time the model orders them the other way: a larger or longer push drives the "
                                  "knee faster into the stiff range of the ligaments, which reverse it sooner."))
            flex = [_turn_flexion(r) for r in rs]
            known = [f for f in flex if f is not None]
            rows.append(Statement(f"{shape}: {what} reach the turning point sooner, read as earlier in the range of motion "
                                  "(at a larger flexion angle)", "p. 259, Figs. 4-5",
                                  "turning flexion " + ", ".join(_fmt_turn_flexion(r) for r in rs),
                                  len(known) >= 2 and all(a > b or a == b == -math.inf for a, b in zip(known[:-1], known[1:])),
                                  "Cases that have not turned by the end of the time axis are left out of the ranking."
                                  if len(known) < len(flex) else ""))

    for cid, printed in ((case_id(RECT, 60.0, 0.05), 0.232), (case_id(EXPSINE, 60.0, 0.05), 0.447)):
        tp = results[cid].metadata.get("turning_point")
        got_t = tp["time"] if tp else math.nan
        rows.append(Statement(f"Fig. 6 labels the end of the {cid} curves t = {printed:.3f} s", "Fig. 6",
                              f"turning point at t = {got_t:.4f} s, flexion {tp['flexion']:.2f} deg" if tp else "no turning point",
                              bool(abs(got_t - printed) <= 0.0015),
                              "" if abs(got_t - printed) <= 0.0015 else
                              f"differs by {abs(got_t - printed) * 1e3:.0f} ms; the tibial mass and inertia are reconstructed (data sheet)",
                              calibrated=cid == case_id(RECT, 60.0, 0.05)))  # the mass was chosen to give 0.232 s
    return rows
