"""Simulation results: a table (one row per time station) and its metadata, plus file I/O."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import write_files, write_with
from ..errors import InputError, KneedynError
from ..model.assembly import (Elements, System, contact_histories, damping_dissipation, gravity_potential, kinetic_energy,
                              strain_energy_history)
from ..model.contact import ContactLaw
from ..model.patella import PATELLA_OUTPUTS, PatellaOutputs
from .newmark import IMPACT_CONTACT, LIFT_OFF
from .status import Status
from .summary import TAIL, column, summary_vector, summary_width

if TYPE_CHECKING:
    import pandas as pd

METADATA_KEY = "kneedyn"


# ---------------------------------------------------------------- result layout


def table_layout(el: Elements) -> list[tuple[str, str]]:
    """(column, unit) of every result column, generated from the model's elements, in order."""
    cols: list[tuple[str, str]] = [("time", "s")]
    for b in el.bodies:
        cols += [(b.columns[0], "m"), (b.columns[1], "m"), (b.columns[2], "deg")]
        if b.flexion:
            cols.append(("flexion", "deg"))
    for c in el.contacts:
        if c.law.unknowns:
            cols += [(c.columns[1], "m"), (c.columns[2], "m"), (c.columns[0], "N")]
        if c.law.separates:
            cols += [(gap_column(c), "m"), (in_contact_column(c), "1")]
    for b in el.bodies:
        cols += [(b.velocity_columns[0], "m/s"), (b.velocity_columns[1], "m/s"), (b.velocity_columns[2], "deg/s")]
    cols += [(ld.name, ld.unit) for ld in el.loads]
    for f in el.forces:
        cols += [(f"F_{f.name}", "N"), (f"L_{f.name}", "m"), (f"dL_{f.name}", "m"), (f"Ldot_{f.name}", "m/s")]
    cols += [(f"F_{b}", "N") for b in el.bundles()]
    for o in el.outputs:
        cols += list(o.columns.items())
    cols += [("KE", "J"), ("U_lig", "J")]
    if any(c.law.compliant for c in el.contacts):
        cols.append(("U_contact", "J"))
    if any(c.law.dissipative for c in el.contacts):
        cols.append(("E_contact", "J"))
    if any(g != 0.0 for g in el.gravity):
        cols.append(("U_grav", "J"))
    if any(f.law.rate_dependent for f in el.forces):
        cols.append(("E_damp", "J"))
    cols += [("W_ext", "J"), ("iterations", "1")]
    return cols


def check_columns(el: Elements) -> None:
    """Refuse a model whose element names make two result columns alike (a load named
    ``flexion``, a bundle ``ext`` beside the load ``F_ext``, a ligament ``PT`` beside the patellar
    tendon): one would overwrite the other."""
    seen: dict[str, int] = {}
    for name, _ in table_layout(el):
        seen[name] = seen.get(name, 0) + 1
    twice = [n for n, k in seen.items() if k > 1]
    if twice:
        raise InputError("names", f"two result columns would be named {twice[0]!r}: rename the load, ligament or bundle "
                         f"that makes it (a load's name is its column; a ligament or bundle X makes F_X, L_X, dL_X, Ldot_X).")


def gap_column(c) -> str:
    """The gap column of a compliant pair: ``gap`` for the knee's (whose force is ``N``)."""
    return "gap" if c.columns[0] == "N" else f"gap_{c.name}"


def in_contact_column(c) -> str:
    return "in_contact" if c.columns[0] == "N" else f"in_contact_{c.name}"


def column_units(el: Elements) -> dict[str, str]:
    """Unit of every result column."""
    return dict(table_layout(el))


def build_table(el: Elements, S: System, time: np.ndarray, Z, V, LF, LL, LR, IT, LD, W, events=None) -> pd.DataFrame:
    """The result table of :func:`table_columns`."""
    import pandas as pd

    return pd.DataFrame(table_columns(el, S, time, Z, V, LF, LL, LR, IT, LD, W, events))


def table_columns(el: Elements, S: System, time: np.ndarray, Z, V, LF, LL, LR, IT, LD, W, events=None) -> dict[str, np.ndarray]:
    """The result table from a solver's arrays (SI; angles in degrees); W is the external work [J].

    Z (n, unknowns), V (n, 3 per body), LF, LL, LR (n, force elements: tension, length,
    lengthening rate), IT (n) Newton iterations, LD (n, body loads: magnitudes); ``events``
    (k, 7) the rigid-unilateral pairs' lift-offs and impacts
    (:data:`kneedyn.solve.newmark.EVENT_FIELDS`): they say when such a pair is in contact and
    what its impacts dissipated."""
    cols: dict[str, np.ndarray] = {"time": np.asarray(time, dtype=np.float64)}
    for k, b in enumerate(el.bodies):
        i = 3 * k
        cols[b.columns[0]] = Z[:, i]
        cols[b.columns[1]] = Z[:, i + 1]
        cols[b.columns[2]] = np.degrees(Z[:, i + 2])
        if b.flexion:
            cols["flexion"] = np.degrees(Z[:, i + 2]) - 180.0
    for k, c in enumerate(el.contacts):
        iz = int(S.ct_z[k])
        if iz >= 0:
            cols[c.columns[1]] = Z[:, iz + 1]
            cols[c.columns[2]] = Z[:, iz + 2]
            cols[c.columns[0]] = Z[:, iz]
    time = cols["time"]
    events = np.zeros((0, 7)) if events is None else np.asarray(events)
    compliant = any(c.law.compliant for c in el.contacts)
    if any(c.law.separates for c in el.contacts):
        gap, u_contact, p_contact = contact_histories(S, np.ascontiguousarray(Z), np.ascontiguousarray(V))
        for m, c in enumerate(el.contacts):
            if c.law.compliant:
                cols[gap_column(c)] = gap[:, m]
                cols[in_contact_column(c)] = (gap[:, m] < 0.0).astype(np.int8)  # 1: the profiles overlap
            elif c.law.separates:  # rigid-unilateral: apart between a lift-off (or a rebound) and the next impact
                cols[gap_column(c)] = gap[:, m]
                cols[in_contact_column(c)] = unilateral_contact(events, m, time)
    for k, b in enumerate(el.bodies):
        i = 3 * k
        cols[b.velocity_columns[0]] = V[:, i]
        cols[b.velocity_columns[1]] = V[:, i + 1]
        cols[b.velocity_columns[2]] = np.degrees(V[:, i + 2])
    for k, ld in enumerate(el.loads):
        cols[ld.name] = LD[:, k]
    for k, f in enumerate(el.forces):
        cols[f"F_{f.name}"] = LF[:, k]
        cols[f"L_{f.name}"] = LL[:, k]
        cols[f"dL_{f.name}"] = LL[:, k] - f.slack_length
        cols[f"Ldot_{f.name}"] = LR[:, k]
    for b, idx in el.bundles().items():
        cols[f"F_{b}"] = LF[:, idx].sum(axis=1)
    for o in el.outputs:
        cols.update(o.table(el, cols))
    cols["KE"] = kinetic_energy(S, V)
    cols["U_lig"] = strain_energy_history(S, np.ascontiguousarray(LL))
    if compliant:
        cols["U_contact"] = u_contact
    if any(c.law.dissipative for c in el.contacts):
        e = np.zeros(time.shape[0])
        if any(c.law.rate_dependent for c in el.contacts):
            e[1:] = np.cumsum(0.5 * (p_contact[1:] + p_contact[:-1]) * np.diff(time))
        if events.shape[0]:  # each impact's loss from its time on
            loss = np.concatenate(([0.0], np.cumsum(events[:, 6])))
            e = e + loss[events_before(events[:, 0], time)]
        cols["E_contact"] = e
    if S.has_gravity:
        cols["U_grav"] = gravity_potential(S, Z)
    if any(f.law.rate_dependent for f in el.forces):
        cols["E_damp"] = damping_dissipation(S, cols["time"], LF, LL, LR)
    cols["W_ext"] = W
    cols["iterations"] = IT
    return cols


#: the energy balance a run must close to (:func:`energy_audit`): the largest |W_ext - (E - E(0))|
#: as a share of the largest energy met; the presets' runs close to 1e-4 or better (docs/model.md)
ENERGY_TOLERANCE = 0.01
#: the two-step alternation of a contact multiplier (:func:`energy_audit`) that is reported as noise
RIPPLE_TOLERANCE = 0.10


def energy_accounted(t) -> np.ndarray:
    """KE + U_lig (+ U_grav, E_damp, U_contact, E_contact where the model has them) [J], what
    W_ext must equal (less their values at the start)."""
    e = np.asarray(t["KE"], dtype=np.float64) + np.asarray(t["U_lig"], dtype=np.float64)
    for col in ("U_grav", "E_damp", "U_contact", "E_contact"):
        if col in t:
            e = e + np.asarray(t[col], dtype=np.float64)
    return e


def energy_audit(t: pd.DataFrame, multipliers: dict[str, np.ndarray]) -> dict[str, Any]:
    """The run's energy balance and its contact forces' step-to-step noise, with a warning when
    either is out of bounds.

    ``balance_error`` = max |W_ext - (E - E(0))| / max(|W_ext|, |E - E(0)|) over the rows, E the
    stored and dissipated energies of :func:`energy_accounted`: a step that creates energy
    (a contact stiffness the step cannot follow, a nearly incompressible layer) shows here.
    ``ripple`` = max |N_i - (N_(i-1) + N_(i+1))/2| / max |N| of each pair's force N: for a rigid
    pair, the undamped period-2 mode of the trapezoidal rule on the constraint force; for a
    compliant one, a stiffness the step does not resolve.
    """
    out: dict[str, Any] = {"tolerance": ENERGY_TOLERANCE, "ripple_tolerance": RIPPLE_TOLERANCE, "warnings": []}
    e = energy_accounted(t)
    w = np.asarray(t["W_ext"], dtype=np.float64)
    ok = np.isfinite(w) & np.isfinite(e)
    if ok.sum() >= 2:
        de = e[ok] - e[ok][0]
        scale = max(float(np.abs(w[ok]).max()), float(np.abs(de).max()))
        gap = w[ok] - de
        if "E_num" in t:  # a damped integrator: the balance closes by E_num >= 0; energy made shows as E_num < 0
            out["numerical_dissipation_J"] = float(np.asarray(t["E_num"])[ok][-1])
            gap = np.minimum(gap, 0.0)
        err = float(np.abs(gap).max() / scale) if scale > 1e-12 else 0.0
        out.update(balance_error=err, energy_scale_J=scale)
        if err > ENERGY_TOLERANCE:
            k = int(np.argmax(np.abs(gap)))
            out["warnings"].append(
                f"the energy balance does not close: at t = {np.asarray(t['time'])[ok][k]:.4g} s the work of the loads "
                f"({w[ok][k]:.4g} J) and the change of stored and dissipated energy ({de[k]:.4g} J) differ by "
                f"{100 * err:.2g} % of the largest energy of the run (tolerance {100 * ENERGY_TOLERANCE:g} %): the step "
                "is too long for the stiffest element or the contact law (reduce dt, or soften the law).")
    else:
        out.update(balance_error=None, energy_scale_J=None)
    ripple = {}
    for name, n in multipliers.items():
        peak = float(np.abs(n).max()) if n.size else 0.0
        if n.size < 3 or peak <= 0.0:
            continue
        r = two_step_alternation(n) / peak
        ripple[name] = r
        if r > RIPPLE_TOLERANCE:
            out["warnings"].append(
                f"the contact force {name} alternates from step to step by up to {100 * r:.3g} % of its peak "
                f"({peak:.4g} N): numerical noise, not to be trusted row by row. A rigid contact's constraint force "
                "rings at steps far below the paper's 1e-4 s or after an impact (--integrator generalized-alpha damps "
                "it); a compliant contact stiffer than the step resolves does the same (reduce dt).")
    out["ripple"] = ripple
    return out


def ripple_mean(x: np.ndarray) -> np.ndarray:
    """(x_k-1 + 2 x_k + x_k+1) / 4 of a multiplier's history (the first and last rows as they are):
    the trapezoidal rule's period-2 ripple on a constraint's force averaged out, second order
    like the rule (docs/model.md, "The ripple after an impact")."""
    x = np.asarray(x, dtype=np.float64)
    if x.size < 3:
        return x.copy()
    return np.concatenate((x[:1], (x[:-2] + 2.0 * x[1:-1] + x[2:]) / 4.0, x[-1:]))


def two_step_alternation(x: np.ndarray, sustained: bool = False) -> float:
    """max_i |x_i - (x_i-1 + x_i+1)/2| of a history (a multiplier's): the amplitude of its
    period-2-step alternation, in x's unit (0 for fewer than 3 rows). It also sees a kink of the
    history (a ligament going taut); with ``sustained`` only alternation that lasts, the largest
    value whose three consecutive second differences alternate in sign, each at least that
    large (an isolated kink is left out)."""
    x = np.asarray(x, dtype=np.float64)
    if x.size < 3:
        return 0.0
    d = x[1:-1] - 0.5 * (x[:-2] + x[2:])
    if not sustained:
        return float(np.abs(d).max())
    if d.size < 3:
        return 0.0
    flips = (np.sign(d[:-2]) * np.sign(d[1:-1]) < 0) & (np.sign(d[1:-1]) * np.sign(d[2:]) < 0)
    least = np.minimum(np.minimum(np.abs(d[:-2]), np.abs(d[1:-1])), np.abs(d[2:]))
    return float(least[flips].max()) if flips.any() else 0.0


#: the event kinds' names, by code (:data:`kneedyn.solve.newmark.LIFT_OFF`, ``IMPACT_REBOUND``, ``IMPACT_CONTACT``)
EVENT_KINDS = ("lift-off", "impact-rebound", "impact-contact")


def unilateral_contact(events: np.ndarray, pair: int, time: np.ndarray) -> np.ndarray:
    """1 at the times a rigid-unilateral pair is in contact (as at the start), 0 while it is apart:
    apart from a lift-off or a rebounding impact to the next impact that ends in contact. A
    row at an event's time has the state after it."""
    ev = events[events[:, 2] == pair] if events.shape[0] else events
    if not ev.shape[0]:
        return np.ones(time.shape[0], dtype=np.int8)
    state = np.concatenate(([1], ev[:, 1] == IMPACT_CONTACT)).astype(np.int8)
    return state[events_before(ev[:, 0], time)]


def events_before(event_times: np.ndarray, time: np.ndarray) -> np.ndarray:
    """For each row, how many events lie before it: those at earlier times, and those at its own
    time unless the next row has the same time (an error-controlled run writes an event's time
    twice, the state before the event and the state after it; a fixed-step row at an event's
    time has the state after it)."""
    n = np.searchsorted(event_times, time, side="right")
    before = np.zeros(time.shape[0], dtype=bool)
    before[:-1] = time[:-1] == time[1:]  # the first of two rows at one time: before the event
    n[before] = np.searchsorted(event_times, time[before], side="left")
    return n


def event_records(el: Elements, events: np.ndarray | None) -> list[dict[str, Any]]:
    """The contact events as records: time [s], kind, pair, gap [m], approach [m/s], impulse [N s],
    dissipated energy [J]."""
    if events is None:
        return []
    return [{"time_s": float(e[0]), "kind": EVENT_KINDS[int(e[1])], "pair": el.contacts[int(e[2])].name,
             "gap_m": float(e[3]), "approach_m_per_s": float(e[4]), "impulse_N_s": float(e[5]), "dissipated_J": float(e[6])}
            for e in events]


def separation_summary(el: Elements, events: np.ndarray | None, t_end: float) -> dict[str, dict[str, Any]]:
    """Per rigid-unilateral pair: how often it lifted off and struck, and its spells apart (count,
    longest [s], total [s]; a spell still open at the end lasts to it)."""
    out = {}
    events = np.zeros((0, 7)) if events is None else events
    for m, c in enumerate(el.contacts):
        if c.law != ContactLaw.RIGID_UNILATERAL:
            continue
        ev = events[events[:, 2] == m]
        spells, since = [], None
        for t, kind in ev[:, :2]:
            if since is not None:  # an impact ends the spell apart
                spells.append(t - since)
                since = None
            if kind != IMPACT_CONTACT:  # a lift-off or a rebound starts one
                since = t
        open_at_end = since is not None
        if open_at_end:
            spells.append(t_end - since)
        out[c.name] = {"lift_offs": int((ev[:, 1] == LIFT_OFF).sum()), "impacts": int((ev[:, 1] != LIFT_OFF).sum()),
                       "spells_apart": len(spells), "longest_apart_s": float(max(spells, default=0.0)),
                       "total_apart_s": float(sum(spells)), "apart_at_end": open_at_end,
                       "dissipated_J": float(ev[:, 6].sum())}
    return out


# ---------------------------------------------------------------- scalar outputs

#: the scalar outputs of a run (what summaries, sweeps and calibrations report): name -> unit;
#: per ligament also ``peak_F_<NAME>`` [N] and ``t_peak_F_<NAME>`` [s]
SCALAR_OUTPUTS: dict[str, str] = {
    "peak_N": "N", "t_peak_N": "s", "min_N": "N", "end_time": "s", "end_flexion": "deg", "min_flexion": "deg",
    "turning_time": "s", "turning_flexion": "deg", "reached_hyperextension": "bool", "contact_tension": "bool",
}
BOOL_OUTPUTS = frozenset(k for k, u in SCALAR_OUTPUTS.items() if u == "bool")


def output_peaks(recipe: dict[str, dict[str, str]], time: np.ndarray, column) -> dict[str, float]:
    """The scalar outputs an element group adds (:meth:`Elements.output_recipe`; a result's
    ``metadata["elements"]["outputs"]``): each the largest value of its column, or that value's
    time [s] (the first maximum, as ``argmax``). ``column(name)`` gives a column as an array."""
    out: dict[str, float] = {}
    for name, col in recipe.get("peaks", {}).items():
        out[name] = float(np.max(column(col)))
    for name, col in recipe.get("peak_times", {}).items():
        out[name] = float(time[int(np.argmax(column(col)))])
    return out


def known_outputs(ligaments: list[str] | tuple[str, ...], patella: bool = False) -> list[str]:
    """Every scalar output :func:`summarize` gives for a model with these ligaments (and a patella)."""
    names = [*ligaments, PatellaOutputs().tendon] if patella else list(ligaments)
    per = [f"{p}{n}" for n in names for p in ("peak_F_", "t_peak_F_")]
    return per + list(SCALAR_OUTPUTS) + (list(PATELLA_OUTPUTS) if patella else [])


def output_unit(name: str) -> str:
    """Unit of a scalar output of :func:`summarize`."""
    if name in SCALAR_OUTPUTS:
        return SCALAR_OUTPUTS[name]
    if name in PATELLA_OUTPUTS:
        return PATELLA_OUTPUTS[name]
    if name.startswith("t_peak_F_"):
        return "s"
    if name.startswith("peak_F_"):
        return "N"
    return "1"


class Result:
    """Result of :func:`kneedyn.simulate`.

    ``table``: pandas DataFrame, one row per time station (units in ``metadata["units"]``; angles
    in degrees). ``metadata``: model parameters, loads, solver settings, package version, status
    and why the run stopped. ``wall_time`` [s] is kept apart so that result files are
    reproducible bit for bit.

    A run's result holds its columns as arrays and builds the DataFrame at the first use of
    ``table``: a command that prints the summary and writes a CSV never imports pandas (its
    import is a quarter of a warm ``kneedyn run``). :meth:`column` reads one column without
    building it. Once ``table`` is built it is the result's table: changes to it are what
    :meth:`save` writes.
    """

    def __init__(self, table: "pd.DataFrame | Mapping[str, np.ndarray]", metadata: dict[str, Any], wall_time: float = 0.0):
        if isinstance(table, Mapping):
            self._columns: dict[str, np.ndarray] | None = {str(k): np.asarray(v) for k, v in table.items()}
            self._frame = None
        else:
            self._columns, self._frame = None, table
        self.metadata = metadata
        self.wall_time = wall_time

    def __repr__(self) -> str:
        return f"Result({self.metadata.get('model', {}).get('name', '?')!r}, {self.rows} rows, status {self.metadata.get('status')})"

    @property
    def table(self) -> "pd.DataFrame":
        if self._frame is None:
            import pandas as pd

            self._frame = pd.DataFrame(self._columns)
            self._columns = None  # the frame is the table from now on (a user may change it)
        return self._frame

    @property
    def column_names(self) -> list[str]:
        return list(self._columns) if self._frame is None else [str(c) for c in self._frame.columns]

    def column(self, name: str) -> np.ndarray:
        """One column of the table as an array (KeyError if the table has none of that name)."""
        return self._columns[name] if self._frame is None else self._frame[name].to_numpy()

    @property
    def rows(self) -> int:
        return len(self.table) if self._frame is not None else len(next(iter(self._columns.values()), ()))

    def _data(self) -> "pd.DataFrame | dict[str, np.ndarray]":
        return self._columns if self._frame is None else self._frame

    @property
    def status(self) -> Status:
        return Status[self.metadata["status"]]

    @property
    def ok(self) -> bool:
        """No numerical failure (the run completed, or stopped at a profile's domain)."""
        return not self.status.is_error

    @property
    def message(self) -> str:
        return self.metadata["message"]

    @property
    def ligament_names(self) -> list[str]:
        return list(self.metadata["model"]["ligaments"])

    def summary(self) -> dict[str, Any]:
        """Peak ligament and contact forces [N], end flexion [deg], stop reason (see :func:`summarize`)."""
        col = self.column
        names = list(self.metadata.get("elements", {}).get("force_elements", {})) or self.ligament_names  # as a raw run's
        out = summarize(col("time"), col("flexion"), col("N"), {n: col(f"F_{n}") for n in names}, self.metadata["status"],
                        self.metadata.get("turning_point"))
        out.update(output_peaks(self.metadata.get("elements", {}).get("outputs", {}), col("time"), col))
        return out

    def save(self, path: str | Path) -> Path:
        """Write the table to ``.csv`` (a plain table, with its metadata in ``<name>.json``
        beside it), ``.parquet`` (metadata in the schema) or ``.mot`` (OpenSim), atomically."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".csv", ".parquet", ".pq", ".mot"):
            raise InputError("--out", f"the output file must end in .csv, .parquet or .mot, got {path.name!r}.")
        if suffix == ".mot":
            write_mot(self, path)
        elif suffix == ".csv":
            write_csv(self._data(), path, self.metadata, float_format="%.12g")
        else:
            write_parquet(self.table, path, self.metadata)
        return path


def write_mot(result: "Result", path: Path) -> Path:
    """OpenSim motion file (``.mot``): tab-separated, ``time`` first, angles in degrees.

    First the coordinates of the model ``kneedyn export-opensim`` writes (``alpha`` [deg], the
    tibial rotation, and ``x0``, ``y0`` [m], its centre of mass in the femur frame), so that
    model plays the file; then ``knee_angle`` = -flexion (OpenSim's knee flexion about +Z is
    negative; the header says so), the contact points [m], the contact force and each ligament
    force [N].
    """
    import pandas as pd

    t = result.table
    cols = {"time": t["time"], "alpha": t["alpha"], "x0": t["x0"], "y0": t["y0"], "knee_angle": -t["flexion"],
            "contact_xc": t["xc"], "contact_xpc": t["xpc"], "contact_force": t["N"]}
    for name in result.ligament_names:
        cols[f"{name}_force"] = t[f"F_{name}"]
    df = pd.DataFrame(cols)
    meta = result.metadata

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="\n") as fh:
            fh.write("kneedyn_" + "_".join(str(meta["model"]["name"]).split()) + "\n")  # one line, whatever the name
            fh.write("version=1\n")
            fh.write(f"nRows={len(df)}\n")
            fh.write(f"nColumns={df.shape[1]}\n")
            fh.write("inDegrees=yes\n")
            fh.write(f"kneedyn {meta.get('version', '')}: alpha, x0, y0 are the coordinates of kneedyn export-opensim's model; "
                     "knee_angle = -flexion (OpenSim's knee flexion about +Z is negative); "
                     "lengths in m, forces in N, femur frame of Moeinzadeh et al. (1983)\n")
            fh.write("endheader\n")
            df.to_csv(fh, sep="\t", index=False, float_format="%.10g", lineterminator="\n")

    return write_with(path, write)


def _meta_json(metadata: dict[str, Any]) -> str:
    return json.dumps(metadata, sort_keys=True, default=_json_default)


def _with_layout(table: "pd.DataFrame | Mapping[str, np.ndarray]", metadata: dict[str, Any]) -> dict[str, Any]:
    """The metadata plus what a reader checks the table against (rows, columns, last row)."""
    cols = _arrays(table)
    names = list(cols)
    rows = len(cols[names[0]]) if names else 0
    last = {c: (float(cols[c][-1]) if rows and cols[c].dtype.kind in "biuf" else None) for c in names[:1]}
    return {**metadata, "table": {"rows": int(rows), "columns": names, "first_column_last_value": last}}


def _arrays(table: "pd.DataFrame | Mapping[str, np.ndarray]") -> dict[str, np.ndarray]:
    """A table's columns as arrays, by name: a DataFrame's, or a mapping's as they are."""
    if isinstance(table, Mapping):
        return {str(k): np.asarray(v) for k, v in table.items()}
    return {str(c): table[c].to_numpy() for c in table.columns}


#: characters a CSV header cell would have to quote
_QUOTED = (",", '"', "\n", "\r")


def csv_bytes(table: "pd.DataFrame | Mapping[str, np.ndarray]", float_format: str) -> bytes:
    """The table as CSV bytes: a header row, then one row per time station; floats by
    ``float_format``, NaN as an empty cell. The bytes are those of pandas' ``to_csv`` (index
    off, ``\\n`` line ends); a table of numeric columns is formatted here, without pandas (a
    quarter of a warm ``kneedyn run`` went to pandas' import, a sixth to its writer)."""
    cols = _arrays(table)
    if not cols or any(a.ndim != 1 or a.dtype.kind not in "biuf" for a in cols.values()) or \
            any(q in name for name in cols for q in _QUOTED):
        import pandas as pd

        frame = table if not isinstance(table, Mapping) else pd.DataFrame(cols)
        return frame.to_csv(index=False, float_format=float_format, lineterminator="\n").encode()
    cells = []
    for a in cols.values():
        if a.dtype.kind == "f":
            cells.append(["" if x != x else float_format % x for x in a.tolist()])
        else:
            cells.append([str(x) for x in a.tolist()])
    lines = [",".join(cols)]
    lines.extend(",".join(row) for row in zip(*cells))
    return ("\n".join(lines) + "\n").encode()


def as_path(value: Any, field: str) -> Path:
    """``value`` as a Path, or an InputError naming ``field``."""
    if not isinstance(value, (str, os.PathLike)):
        raise InputError(field, f"expected a file path, got {type(value).__name__}.")
    return Path(value)


def sidecar(path: str | Path) -> Path:
    """The JSON file holding a CSV result's metadata: ``run.csv`` -> ``run.json``."""
    return Path(path).with_suffix(".json")


def frame_digest(df: pd.DataFrame) -> str:
    """SHA-256 of a table's column names, dtypes and values (what a Parquet file stores exactly)."""
    h = hashlib.sha256()
    for c in df.columns:
        a = np.ascontiguousarray(df[c].to_numpy())
        h.update(f"{c}\0{a.dtype.str}\0".encode())
        h.update(a.tobytes() if a.dtype != object else repr(a.tolist()).encode())
    return h.hexdigest()


def _check_sidecar_free(side: Path) -> None:
    """Refuse to overwrite a JSON file beside a CSV that is not a kneedyn sidecar."""
    if side.is_dir():
        raise InputError(str(side), "a directory has the name of the table's metadata file; choose another output name.")
    if not side.exists():
        return
    try:
        old = json.loads(side.read_bytes())
    except (OSError, ValueError):
        old = None
    if not (isinstance(old, dict) and isinstance(old.get("table"), dict) and "columns" in old["table"]):
        raise InputError(str(side), "this file is not the metadata of a kneedyn table, and writing the table here would "
                         "overwrite it; choose another output name.")


def write_csv(table: "pd.DataFrame | Mapping[str, np.ndarray]", path: Path, metadata: dict[str, Any],
              float_format: str = "%.6g") -> Path:
    """A plain CSV table (header row first; any tool reads it as it is) and its metadata as JSON
    beside it (``<name>.json``), written as a unit (:func:`kneedyn.atomic.write_files`); the
    metadata records the SHA-256 of the table's bytes, which :func:`read_result` checks."""
    path = Path(path)
    side = sidecar(path)
    _check_sidecar_free(side)
    body = csv_bytes(table, float_format)
    meta = _with_layout(table, metadata)
    meta["table"]["sha256"] = hashlib.sha256(body).hexdigest()
    text = json.dumps(meta, indent=1, sort_keys=True, default=_json_default) + "\n"
    write_files({path: body, side: text.encode()})
    return path


def write_parquet(df: pd.DataFrame, path: Path, metadata: dict[str, Any]) -> Path:
    """Parquet with the metadata JSON under the schema key ``kneedyn`` (pandas' own key kept), atomically;
    the metadata records the digest of the table's values (:func:`frame_digest`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tab = pa.Table.from_pandas(df, preserve_index=False)
    meta = _with_layout(df, metadata)
    meta["table"]["values_sha256"] = frame_digest(df)
    tab = tab.replace_schema_metadata({**(tab.schema.metadata or {}), METADATA_KEY.encode(): _meta_json(meta).encode()})
    return write_with(path, lambda tmp: pq.write_table(tab, tmp))


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata of a CSV (its JSON sidecar, or an older file's first comment line) or Parquet
    file written by kneedyn."""
    path = as_path(path, "path")
    if not path.is_file():
        raise InputError(str(path), "the file does not exist." if not path.exists() else "this is a directory, not a file.")
    if path.suffix.lower() not in (".csv", ".parquet", ".pq"):
        raise InputError(str(path), "kneedyn reads back the .csv and .parquet files it writes (a .mot is for OpenSim).")
    if path.suffix.lower() == ".csv":
        side = sidecar(path)
        if side.is_file():
            try:
                return json.loads(side.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise InputError(str(side), f"the metadata file is not valid JSON ({exc}).") from None
        try:
            with path.open() as fh:
                first = fh.readline()
        except UnicodeDecodeError:
            raise InputError(str(path), "not a kneedyn file (not text).") from None
        prefix = f"# {METADATA_KEY}: "
        if not first.startswith(prefix):
            raise InputError(str(path), f"not a kneedyn result (no metadata: {side.name} is missing).")
        try:
            return json.loads(first[len(prefix):])
        except json.JSONDecodeError as exc:
            raise InputError(str(path), f"the metadata line is not valid JSON ({exc}).") from None
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        raw = (pq.read_schema(path).metadata or {}).get(METADATA_KEY.encode())
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(str(path), f"not a readable Parquet file ({exc}).") from None
    if raw is None:
        raise InputError(str(path), "not a kneedyn file (no metadata).")
    try:
        return json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(str(path), f"the metadata in the file is not valid JSON ({exc}).") from None


def summarize(time: np.ndarray, flexion: np.ndarray, nforce: np.ndarray, ligament_forces: dict[str, np.ndarray],
              status: str, turning: dict[str, float] | None) -> dict[str, Any]:
    """The scalar outputs of one run (:data:`SCALAR_OUTPUTS`), as tables, sweeps and calibrations report them.

    ``peak_F_<NAME>`` [N] and its time ``t_peak_F_<NAME>`` [s]; ``peak_N``, ``min_N`` [N] and ``t_peak_N`` [s];
    ``end_time`` [s]; ``end_flexion``, ``min_flexion`` [deg]; ``turning_time`` [s] and
    ``turning_flexion`` [deg] (None without a turning point); ``reached_hyperextension`` (the run
    stopped at the flexion limit); ``contact_tension`` (N < 0 occurred); ``status``.
    """
    names = list(ligament_forces)
    rows = len(time)
    lf = np.column_stack([ligament_forces[k] for k in names]) if names else np.zeros((rows, 0))
    v = np.empty(summary_width(len(names)))
    summary_vector(column(time), column(flexion), column(nforce), 0, np.ascontiguousarray(lf, dtype=np.float64), rows, v)
    return summary_dict(names, v, status, turning)


def summary_dict(names: list[str], v: np.ndarray, status: str, turning: dict[str, float] | None) -> dict[str, Any]:
    """:func:`summarize`'s record from a :func:`~kneedyn.solve.summary.summary_vector` ``v`` of the
    force elements ``names``, the run's ``status`` name and its turning point (None: none)."""
    out: dict[str, Any] = {}
    for k, name in enumerate(names):
        out[f"peak_F_{name}"] = float(v[2 * k])
        out[f"t_peak_F_{name}"] = float(v[2 * k + 1])
    out.update(zip(TAIL, (float(x) for x in v[2 * len(names):])))
    out["turning_time"] = turning["time"] if turning else None
    out["turning_flexion"] = turning["flexion"] if turning else None
    out["reached_hyperextension"] = status == "FLEXION_LIMIT"
    out["contact_tension"] = bool(out["min_N"] < 0.0)
    out["status"] = status
    return out


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj)}")


def read_result(path: str | Path) -> Result:
    """Read a file written by :meth:`Result.save`; refuse a table that disagrees with its
    metadata (fewer rows, other columns, another last row: a truncated or edited file)."""
    import pandas as pd
    import pyarrow as pa

    path = as_path(path, "path")
    meta = read_metadata(path)
    if not isinstance(meta, dict) or "model" not in meta:
        raise InputError(str(path), "not a kneedyn run result (its metadata has no model; a sweep part or a report table?).")
    layout = meta.get("table")
    if isinstance(layout, dict) and "sha256" in layout and path.suffix.lower() == ".csv":
        if hashlib.sha256(path.read_bytes()).hexdigest() != layout["sha256"]:
            raise InputError(str(path), f"the table's bytes are not those its metadata ({sidecar(path).name}) records: the "
                             "table was edited, cut short, or belongs to another run.")
    try:
        if path.suffix.lower() == ".csv":
            table = pd.read_csv(path, comment="#")
        else:
            table = pd.read_parquet(path)
    except (pa.ArrowInvalid, OSError, pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(str(path), f"the table cannot be read ({exc}).") from None
    if isinstance(layout, dict) and "values_sha256" in layout and frame_digest(table) != layout["values_sha256"]:
        raise InputError(str(path), "the table's values are not those its metadata records: the file was edited.")
    if layout is not None:
        if len(table) != layout["rows"] or list(table.columns) != layout["columns"]:
            raise InputError(str(path), f"the table has {len(table)} rows and {table.shape[1]} columns but its metadata records "
                             f"{layout['rows']} and {len(layout['columns'])}: the file is truncated or was edited.")
        for col, last in layout.get("first_column_last_value", {}).items():
            if last is not None and len(table) and abs(float(table[col].iloc[-1]) - last) > 1e-9 * max(1.0, abs(last)):
                raise InputError(str(path), f"the last row ({col} = {table[col].iloc[-1]}) is not the one recorded ({last}).")
    bad = [c for c in table.columns if not pd.api.types.is_numeric_dtype(table[c])]
    if bad:
        raise InputError(str(path), f"column {bad[0]!r} holds values that are not numbers.")
    return Result(table=table, metadata=meta)


class SimulationFailed(KneedynError):
    """A run stopped for a numerical or physical reason; ``result`` holds the rows computed."""

    def __init__(self, result: Result):
        self.result = result
        super().__init__(result.message)
