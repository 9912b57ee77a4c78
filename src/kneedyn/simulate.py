"""The facade: ``simulate(model, force=..., moment=..., t_end=..., dt=...)``."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from ._notice import compile_notice
from ._version import __version__
from .errors import InputError, check_flag, check_number
from .model.assembly import (Elements, RunState, System, Unknown, assemble, build_system, contact_memory_history,
                             external_work, run_state)
from .model.contact import PAR_CHI, ContactLaw
from .model.knee import KneeModel
from .model.loads import BodyLoad, Load, ZeroLoad, paper_force, paper_moment
from .solve import adaptive as _adaptive, newmark as _newmark
from .solve.adaptive import CONTROL, DEFAULT_TOL, FULL, STAT_FIELDS, adaptive_stepper, resample
from .solve.newmark import EVENT_FIELDS, NewtonSettings, call_kernel, fixed_stepper, generalized_alpha, new_work
from .solve.result import (EVENT_KINDS, Result, SimulationFailed, check_columns, table_columns, column_units, energy_accounted, energy_audit,
                           event_records, output_peaks, separation_summary, summarize, unilateral_contact)
from .solve.integrators import GENERALIZED_ALPHA, NEWMARK, check_integrator
from .solve.status import DESCRIPTION, Status


DEFAULT_DT = 1e-4  #: the paper's time step [s]
MAX_STEPS = 10_000_000  #: about 2 GB of result arrays with four ligaments
EVENT_CAPACITY = 100_000  #: the contact events a run can list (more: the run stops as chatter, its rows kept)


@dataclass(frozen=True)
class SolverSettings:
    """How a run is stepped and when it stops (the keywords of :func:`simulate`)."""

    t_end: float = 0.6
    dt: float = 1e-4
    stop_flexion_deg: float | None = -6.0
    stop_at_turning_point: bool = False
    turning_tolerance_deg: float = 2.0
    unilateral: bool = False
    newton: NewtonSettings = NewtonSettings()
    #: error-controlled steps (:mod:`kneedyn.solve.adaptive`): dt is then the first step's length
    adaptive: bool = False
    tol: float = DEFAULT_TOL  #: the local error per adaptive step [m for translations, rad for rotations]
    output_dt: float | None = None  #: adaptive output on this uniform grid [s]; None: at the accepted steps
    max_step: float | None = None  #: the longest adaptive step [s]; None: no limit but t_end
    min_step: float = 1e-9  #: the shortest adaptive step [s]: a step that fails there stops the run
    #: the time integrator: "newmark" (the paper's average acceleration, no numerical damping) or
    #: "generalized-alpha" (Arnold & Bruls 2007 for index-3 constrained systems, damping the
    #: multipliers' period-2 ripple; :func:`kneedyn.solve.newmark.generalized_alpha`)
    integrator: str = NEWMARK
    #: generalized-alpha: the spectral radius at infinite frequency, 0 <= rho_inf <= 1 (1: no
    #: damping, the trapezoidal rule); None: :data:`~kneedyn.solve.integrators.DEFAULT_RHO_INF`
    rho_inf: float | None = None

    def __post_init__(self) -> None:
        for name in ("t_end", "dt", "turning_tolerance_deg", "tol", "min_step"):
            check_number(getattr(self, name), name)
        for name in ("stop_flexion_deg", "output_dt", "max_step"):
            check_number(getattr(self, name), name, optional=True)
        for name in ("stop_at_turning_point", "unilateral", "adaptive"):
            check_flag(getattr(self, name), name)
        if not isinstance(self.newton, NewtonSettings):
            raise InputError("newton", f"expected a kneedyn NewtonSettings, got {type(self.newton).__name__}.")
        self._check_integrator()
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise InputError("dt", f"the time step must be a finite number > 0 s, got {self.dt}.")
        if not (math.isfinite(self.t_end) and self.t_end > 0.0):
            raise InputError("t_end", f"the end time must be a finite number > 0 s, got {self.t_end}.")
        if not self.adaptive:
            for name in ("output_dt", "max_step"):
                if getattr(self, name) is not None:
                    raise InputError(name, f"{name} applies to error-controlled steps only: give adaptive=True "
                                     f"(kneedyn run --adaptive), or leave {name} out.")
        if self.stop_flexion_deg is not None and not math.isfinite(self.stop_flexion_deg):
            raise InputError("stop_flexion", f"the flexion limit must be a finite angle in degrees, got {self.stop_flexion_deg}.")
        if not (math.isfinite(self.turning_tolerance_deg) and self.turning_tolerance_deg > 0.0):
            raise InputError("turning_tolerance_deg", f"must be a positive angle in degrees, got {self.turning_tolerance_deg}.")
        if not (0.0 < self.newton.rtol < 1.0) or self.newton.max_iter < 1:
            raise InputError("newton", "Newton settings need 0 < rtol < 1 and max_iter >= 1.")
        if self.adaptive:
            self._check_adaptive()
            return
        if self.steps < 1:
            raise InputError("t_end", f"the end time {self.t_end} s is shorter than one time step {self.dt} s.")
        if abs(self.steps * self.dt - self.t_end) > 1e-9 * self.t_end:
            raise InputError("t_end", f"the end time {self.t_end:g} s is not a whole number of time steps of {self.dt:g} s "
                             f"(the last step would end at {self.steps * self.dt:.6g} s); choose t_end = k dt.")
        if self.steps > MAX_STEPS:
            raise InputError("dt", f"t_end / dt = {self.steps:,} steps is more than {MAX_STEPS:,} (the result arrays alone "
                             f"would need about {self.steps * 200 / 2**30:.0f} GB); use a larger dt or a shorter t_end.")

    def _check_integrator(self) -> None:
        object.__setattr__(self, "rho_inf", check_integrator(self.integrator, self.rho_inf))
        if self.integrator == NEWMARK:
            return
        if self.adaptive:
            raise InputError("integrator", "the error-controlled steps (adaptive) use the paper's rule, whose error "
                             "estimate and consistent restarts are the trapezoidal rule's: give integrator = "
                             "\"newmark\" with adaptive, or fixed steps with generalized-alpha.")

    @property
    def genalpha(self) -> bool:
        return self.integrator == GENERALIZED_ALPHA

    def _check_adaptive(self) -> None:
        if not (math.isfinite(self.tol) and self.tol > 0.0):
            raise InputError("tol", f"the local error tolerance must be a finite number > 0 (m and rad), got {self.tol}.")
        floor = min(self.newton.atol_length, self.newton.atol_angle)
        if self.tol < floor:
            raise InputError("tol", f"a local error of {self.tol:g} per step is below the Newton iteration's floor "
                             f"({floor:g} m and rad, NewtonSettings.atol_length and atol_angle), which no step can "
                             f"resolve: give tol >= {floor:g}.")
        if not (math.isfinite(self.min_step) and 0.0 < self.min_step <= self.dt):
            raise InputError("min_step", f"the shortest step must be > 0 s and at most the first step dt = {self.dt:g} s, "
                             f"got {self.min_step}.")
        if self.max_step is not None and not (math.isfinite(self.max_step) and self.max_step >= self.dt):
            raise InputError("max_step", f"the longest step must be a finite number of seconds, at least the first step "
                             f"dt = {self.dt:g} s, got {self.max_step}.")
        if self.output_dt is not None:
            if not (math.isfinite(self.output_dt) and self.output_dt > 0.0):
                raise InputError("output_dt", f"the output interval must be a finite number > 0 s, got {self.output_dt}.")
            if self.t_end / self.output_dt > MAX_STEPS:
                raise InputError("output_dt", f"t_end / output_dt = {self.t_end / self.output_dt:,.0f} rows is more than "
                                 f"{MAX_STEPS:,}; use a larger output_dt.")

    @property
    def steps(self) -> int:
        return int(round(self.t_end / self.dt))

    def describe(self) -> dict[str, Any]:
        """What result files record."""
        out = {
            "method": "newmark-average-acceleration+newton-raphson",
            "dt_s": float(self.dt), "t_end_s": float(self.t_end), "steps_requested": self.steps,
            "stop_flexion_deg": self.stop_flexion_deg, "stop_at_turning_point": bool(self.stop_at_turning_point),
            "turning_tolerance_deg": float(self.turning_tolerance_deg),
            "unilateral": bool(self.unilateral), "newton": asdict(self.newton),
            "integrator": self.integrator,
        }
        if self.genalpha:
            am, af, beta, gamma = (float(x) for x in generalized_alpha(self.rho_inf))
            out["method"] = "generalized-alpha (arnold-bruls 2007, index-3)+newton-raphson"
            out["rho_inf"] = float(self.rho_inf)
            out["generalized_alpha"] = {"alpha_m": am, "alpha_f": af, "beta": beta, "gamma": gamma}
        if self.adaptive:
            out["method"] += "+error-controlled-steps (zienkiewicz-xie)"
            del out["dt_s"], out["steps_requested"]
            out["adaptive"] = {"tol": float(self.tol), "first_step_s": float(self.dt), "min_step_s": float(self.min_step),
                               "max_step_s": None if self.max_step is None else float(self.max_step),
                               "output": "accepted steps" if self.output_dt is None else
                               "uniform grid by the steps' cubic Hermite interpolant",
                               "output_dt_s": None if self.output_dt is None else float(self.output_dt)}
        return out


#: a contact force counts as tension below -TENSION_FLOOR x its largest magnitude (a converged
#: Newton iterate of a force that touches zero carries round-off of that order, not a pull)
TENSION_FLOOR = 1e-6
def numerical_dissipation(table) -> np.ndarray:
    """E_num [J]: the energy the integrator's numerical damping took out since the start, what
    closes the balance W_ext = Delta(KE + U_lig + U_grav + U_contact + E_damp + E_contact) + E_num
    (:func:`~kneedyn.solve.result.energy_accounted`; about 0 for the paper's rule, which conserves
    the discrete energy of a conservative system)."""
    e = energy_accounted(table)
    return np.asarray(table["W_ext"], dtype=np.float64) - (e - e[0])


def _tension_record(time_s: np.ndarray, nforce: np.ndarray, bilateral: bool = True) -> dict[str, Any]:
    neg = nforce < -TENSION_FLOOR * max(float(np.abs(nforce).max()) if nforce.size else 0.0, 1.0)
    if not neg.any():
        return {"occurred": False, "bilateral": bilateral}
    idx = np.flatnonzero(neg)
    k = int(idx[np.argmin(nforce[idx])])
    peak = float(nforce.max())
    return {
        "occurred": True,
        "first_time_s": float(time_s[idx[0]]),
        "last_time_s": float(time_s[idx[-1]]),
        "steps": int(idx.size),
        "min_N": float(nforce[k]),
        "time_of_min_N_s": float(time_s[k]),
        "relative_to_peak_N": float(-nforce[k] / peak) if peak > 0 else None,
        "bilateral": bilateral,
    }


def simulate(
    model: KneeModel,
    force: Load | None = None,
    moment: Load | None = None,
    *,
    loads: Sequence[BodyLoad] = (),
    t_end: float = 0.6,
    dt: float | None = None,
    stop_flexion_deg: float | None = -6.0,
    stop_at_turning_point: bool = False,
    turning_tolerance_deg: float = 2.0,
    unilateral: bool = False,
    newton: NewtonSettings = NewtonSettings(),
    adaptive: bool = False,
    tol: float = DEFAULT_TOL,
    output_dt: float | None = None,
    max_step: float | None = None,
    min_step: float = 1e-9,
    integrator: str | None = None,
    rho_inf: float | None = None,
    throw: bool = True,
) -> Result:
    """Simulate the knee from its starting configuration at rest.

    Parameters
    ----------
    model : the knee (e.g. ``kneedyn.load_preset("moeinzadeh1983")``).
    force : external force F_e(t) [N] perpendicular to the tibial axis through the centre of
        mass; positive extends the knee. ``None``: no force.
    moment : external moment M_e(t) [N m]; positive extends the knee. ``None``: no moment.
    loads : further body loads (:class:`kneedyn.BodyLoad`: a time history applied as a force
        along a body-fixed direction through a body-fixed point, or as a moment), each with
        its own result column.
    t_end : end time [s]. dt : time step [s]; ``None``: the model's own (a preset's ``[solver] dt``,
        ``model.recommended_dt``), else the paper's 1e-4 s.
    stop_flexion_deg : stop when flexion [deg] reaches this value (the paper: -6, i.e. 6 deg of
        hyperextension); ``None`` disables.
    stop_at_turning_point : stop at the turning point, where the extension reverses (the
        row of least flexion, confirmed once flexion has risen ``turning_tolerance_deg`` [deg]
        above it; the table ends at the turning point). The hysteresis keeps the fast
        anterior-posterior rocking of the tibia, whose flexion velocity changes sign many times,
        from being taken for the reversal.
    unilateral : treat contact tension (N < 0) as a stopping error instead of recording it.
    newton : Newton-Raphson settings (the paper's 0.01 % increment rule by default).
    adaptive : error-controlled steps (:mod:`kneedyn.solve.adaptive`): the same Newmark step, its
        length chosen so that the Zienkiewicz-Xie estimate of each step's local error stays below
        ``tol`` [m for translations, rad for rotations]; ``dt`` is then the first step. The
        default tol keeps the paper's cases within 0.01 deg of flexion and 0.5 % of the peak
        forces of the reference. Fixed steps of dt are the default: the paper's method.
    output_dt : with ``adaptive``, rows on this uniform grid [s] (the steps' cubic Hermite
        interpolant) instead of at the accepted steps. max_step, min_step : the longest adaptive
        step [s], and the shortest (a step that fails there stops the run).
    integrator : "newmark" (the paper's rule) or "generalized-alpha" (numerically damped: the
        contact forces carry no period-2 ripple); ``None``: the model's own (a preset's
        ``[solver] integrator``), else "newmark". rho_inf : generalized-alpha's spectral radius at
        infinite frequency, 0 <= rho_inf <= 1 (default 0.9; 1: no damping).
    throw : raise :class:`SimulationFailed` (with ``.result`` holding the rows computed) when the
        run stops for a failure (Newton, non-finite values, contact tension with
        ``unilateral``); with ``False`` the status is only recorded. A contact point leaving its
        profile's domain ends the run without raising: ``result.status`` says so.

    Examples
    --------
    >>> import kneedyn
    >>> m = kneedyn.load_preset("moeinzadeh1983")
    >>> r = kneedyn.simulate(m, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.1)
    >>> r.table["flexion"].iloc[-1] < r.table["flexion"].iloc[0]
    True
    """
    model_dt = dt is None and getattr(model, "recommended_dt", None) is not None
    if dt is None:
        dt = getattr(model, "recommended_dt", None) or DEFAULT_DT
    if integrator is None:
        integrator = getattr(model, "recommended_integrator", None) or NEWMARK
        if rho_inf is None and integrator == GENERALIZED_ALPHA:
            rho_inf = getattr(model, "recommended_rho_inf", None)
    try:
        settings = SolverSettings(t_end=t_end, dt=dt, stop_flexion_deg=stop_flexion_deg,
                                  stop_at_turning_point=stop_at_turning_point, turning_tolerance_deg=turning_tolerance_deg,
                                  unilateral=unilateral, newton=newton, adaptive=adaptive, tol=tol, output_dt=output_dt,
                                  max_step=max_step, min_step=min_step, integrator=integrator, rho_inf=rho_inf)
    except InputError as exc:
        if model_dt and exc.field in ("dt", "t_end", "min_step", "max_step"):
            raise InputError(exc.field, f"{str(exc).split(': ', 1)[1]} (dt = {dt:g} s is the model file's [solver] dt; "
                             "give dt (kneedyn run --dt) to override it).") from None
        raise
    raw = integrate(model, force, moment, loads=loads, settings=settings)
    cols = raw.columns()  # the result's table, as arrays (the DataFrame is built when it is first asked for)
    meta: dict[str, Any] = {
        "package": "kneedyn", "version": __version__,
        "model": model.to_dict(),
        "loads": {"force": raw.force.describe(), "moment": raw.moment.describe(),
                  **{ld.name: ld.describe() for ld in raw.elements.loads[2:]}},
        "elements": raw.elements.describe(),
        "solver": raw.settings,
        "start": {"x0_m": raw.start[0], "y0_m": raw.start[1], "alpha_deg": math.degrees(raw.start[2]),
                  "flexion_deg": math.degrees(raw.start[2]) - 180.0, "N_N": float(raw.nforce[0])},
        "units": {**column_units(raw.elements), **({"E_num": "J"} if "E_num" in cols else {})},
        "status": raw.status.name,
        "steps": raw.settings["adaptive"]["steps"]["accepted"] if adaptive else raw.rows - 1,
        "stopped_at_s": float(cols["time"][-1]),
        "contact_tension": _tension_record(cols["time"], raw.nforce,
                                           raw.elements.contacts[0].law == ContactLaw.RIGID if raw.elements.contacts else True),
        "newton_iterations": {"total": int(raw.IT.sum()), "max": int(raw.IT.max())},
    }
    if raw.system.has_unilateral:
        meta["contact_events"] = raw.event_list()
        meta["contact_event_fields"] = {"time_s": "s", "kind": " | ".join(EVENT_KINDS), "pair": "name",
                                        "gap_m": "m", "approach_m_per_s": "m/s (penetration rate; < 0 parting)",
                                        "impulse_N_s": "N s", "dissipated_J": "J"}
        meta["separations"] = separation_summary(raw.elements, raw.events, float(raw.time[-1]))
    turning = raw.turning()
    if turning:
        meta["turning_point"] = turning
    meta["stiffness"] = stiffness = raw.stiffness_check()
    rigid = {c.columns[0]: cols[c.columns[0]] for c in raw.elements.contacts if c.law.unknowns}
    meta["energy_audit"] = audit = energy_audit(cols, rigid)
    meta["warnings"] = ([stiffness["warning"]] if stiffness["warning"] else []) + audit["warnings"]
    meta["message"] = raw.message
    result = Result(table=cols, metadata=meta, wall_time=raw.wall)
    if throw and raw.status.is_error:
        raise SimulationFailed(result)
    return result


@dataclass
class RawRun:
    """What the stepper returns, trimmed to the rows computed (SI, angles in radians)."""

    elements: Elements
    system: System
    force: Load
    moment: Load
    settings: dict[str, Any]
    start: tuple[float, float, float]
    status: Status
    rows: int
    turn_row: int
    message: str
    wall: float
    Z: np.ndarray  #: (rows, unknowns)
    V: np.ndarray  #: (rows, coordinates) velocities
    LF: np.ndarray  #: (rows, force elements) tensions [N]
    LL: np.ndarray  #: lengths [m]
    LR: np.ndarray  #: lengthening rates [m/s]
    IT: np.ndarray  #: Newton iterations per step
    LD: np.ndarray  #: (rows, body loads) magnitudes
    WE: np.ndarray  #: work of the steps split at load jumps or contact events (NaN elsewhere)
    events: np.ndarray = None  #: (events, 7) the rigid-unilateral pairs' lift-offs and impacts (:data:`EVENT_FIELDS`)
    T: np.ndarray = None  #: (rows) the rows' times [s] of an adaptive run (None: the fixed grid k dt)

    def event_list(self) -> list[dict[str, Any]]:
        """The contact events as records (what the result's metadata lists)."""
        return event_records(self.elements, self.events)

    @property
    def time(self) -> np.ndarray:
        if self.T is not None:
            return self.T
        return np.arange(self.rows) * self.settings["dt_s"]

    @property
    def step(self) -> float:
        """The (longest) step [s]: what the stiffness check compares with the stiffest mode."""
        if "adaptive" in self.settings:
            h = self.settings["adaptive"]["steps"]["largest_step_s"]
            return h if math.isfinite(h) else self.settings["adaptive"]["first_step_s"]
        return self.settings["dt_s"]

    @property
    def flexion_deg(self) -> np.ndarray:
        return np.degrees(self.Z[:, self.elements.flexion_index()]) - 180.0

    @property
    def nforce(self) -> np.ndarray:
        """The (first) contact pair's force N [N]."""
        return self.Z[:, int(self.system.ct_z[0])]

    def turning(self) -> dict[str, float] | None:
        if self.turn_row < 0:
            return None
        return {"time": float(self.time[self.turn_row]), "flexion": float(self.flexion_deg[self.turn_row])}

    def columns(self) -> dict[str, np.ndarray]:
        """The result table's columns as arrays (:func:`kneedyn.solve.result.table_columns`), with
        the external work and, under generalized-alpha, E_num before it."""
        nq = self.system.nq
        work = external_work(self.system, np.ascontiguousarray(self.Z[:, :nq]), np.ascontiguousarray(self.LD), self.WE)
        cols = table_columns(self.elements, self.system, self.time, self.Z, self.V, self.LF, self.LL, self.LR, self.IT,
                             self.LD, work, self.events)
        if self.settings.get("integrator") == GENERALIZED_ALPHA:
            e_num, ordered = numerical_dissipation(cols), {}
            for c, a in cols.items():
                if c == "W_ext":
                    ordered["E_num"] = e_num
                ordered[c] = a
            cols = ordered
        return cols

    def table(self):
        """The result table (:func:`kneedyn.solve.result.build_table`), with the external work."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def contact_modes(self) -> np.ndarray:
        """(rows, pairs) 1 where a rigid-unilateral pair is apart at that row (from the run's
        events: :func:`~kneedyn.solve.result.unilateral_contact`), else 0."""
        nc = len(self.elements.contacts)
        modes = np.zeros((self.rows, nc), dtype=np.int64)
        if self.events is None or not self.system.has_unilateral:
            return modes
        for k, c in enumerate(self.elements.contacts):
            if c.law == ContactLaw.RIGID_UNILATERAL:
                modes[:, k] = 1 - unilateral_contact(self.events, k, self.time)
        return modes

    def contact_memories(self) -> np.ndarray:
        """(rows, pairs) each restitution law's impact memory [m/s] in force at that row
        (:func:`~kneedyn.model.assembly.contact_memory_history`), else 0."""
        if not np.any(self.system.ct_par[:, PAR_CHI] != 0.0):
            return np.zeros((self.rows, len(self.elements.contacts)))
        nq = self.system.nq
        return contact_memory_history(self.system, np.ascontiguousarray(self.Z), np.ascontiguousarray(self.V[:, :nq]))

    def stiffness_check(self) -> dict[str, Any]:
        """The highest natural frequency met in the run against the step (:func:`highest_frequency`).

        Evaluated at the start and at each force element's peak tension, where the tangent
        stiffness of the tension-stiffening laws is largest; a warning sentence when
        omega_max dt exceeds :data:`OMEGA_DT_LIMIT`.
        """
        dt = self.step
        rows = {0, *(int(np.argmax(self.LF[:, k])) for k in range(self.LF.shape[1]))}
        modes, mems = self.contact_modes(), self.contact_memories()
        apart = np.flatnonzero(modes.any(axis=1))
        if apart.size:  # a row apart, where the open pairs' constraints are gone
            rows.add(int(apart[apart.size // 2]))
        best, at = 0.0, 0
        evaluated = []
        for r in sorted(rows):
            # each row with the run's state in force at it (its contact modes and memories)
            w = highest_frequency(self.system, self.Z[r], self.V[r], self.LD[r], run_state(self.system, modes[r], mems[r]))
            evaluated.append({"t_s": float(self.time[r]), "omega_rad_s": w, "open_pairs": int(modes[r].sum())})
            if w > best:  # a NaN (an unevaluable state) never wins
                best, at = w, r
        wdt = best * dt
        t_at = float(self.time[at])
        out: dict[str, Any] = {"omega_max_rad_s": best, "at_s": t_at, "omega_max_dt": wdt, "limit_omega_dt": OMEGA_DT_LIMIT,
                               "period_error_estimate": wdt * wdt / 12.0, "warning": "", "rows": evaluated}
        if wdt > OMEGA_DT_LIMIT and "adaptive" in self.settings:
            # the local error estimate controls each step's accuracy; a long step taken where the
            # stiff mode is not excited is what error control is for, not a loss of accuracy
            out["note"] = (f"omega dt = {wdt:.3g} at the longest step; no warning: the steps are error-controlled "
                           f"(tol {self.settings['adaptive']['tol']:g}).")
        elif wdt > OMEGA_DT_LIMIT:
            out["warning"] = (f"the stiffest mode (omega = {best:.4g} rad/s at t = {t_at:.4g} s) has omega dt = {wdt:.3g} > "
                              f"{OMEGA_DT_LIMIT:g}: its period is resolved by {2 * math.pi / wdt:.1f} steps (error about "
                              f"{100 * wdt * wdt / 12:.2g} %); the results may miss the documented accuracy: reduce "
                              f"{'max_step' if 'adaptive' in self.settings else 'dt'} below {OMEGA_DT_LIMIT / best:.3g} s.")
        return out

    def summary(self) -> dict[str, Any]:
        """The scalar outputs (:func:`kneedyn.solve.result.summarize`) without building the table."""
        out = summarize(self.time, self.flexion_deg, self.nforce,
                        {f.name: self.LF[:, k] for k, f in enumerate(self.elements.forces)}, self.status.name, self.turning())
        el = self.elements
        if el.outputs:  # the columns they read: the pairs' forces and the loads' magnitudes
            cols = {c.columns[0]: self.Z[:, int(self.system.ct_z[k])] for k, c in enumerate(el.contacts) if c.law.unknowns}
            cols.update({ld.name: self.LD[:, k] for k, ld in enumerate(el.loads)})
            out.update(output_peaks(el.output_recipe(), self.time, cols.__getitem__))
        return out


def integrate(model: KneeModel, force: Load | None = None, moment: Load | None = None, *,
              loads: Sequence[BodyLoad] = (), settings: SolverSettings = SolverSettings()) -> RawRun:
    """Run the compiled stepper; :func:`simulate` turns this into a :class:`Result`."""
    return integrate_elements(model_elements(model, force, moment, loads), settings=settings)


def model_elements(model: KneeModel, force: Load | None = None, moment: Load | None = None,
                   loads: Sequence[BodyLoad] = ()) -> Elements:
    """The element tables of ``model`` under the paper's ``force`` and ``moment`` and ``loads``
    (what :func:`integrate` runs), with its checks of the arguments."""
    if not isinstance(model, KneeModel):
        raise InputError("model", f"expected a kneedyn.KneeModel (e.g. kneedyn.load_preset(\"moeinzadeh1983\")), got {type(model).__name__}.")
    force = force if force is not None else ZeroLoad()
    moment = moment if moment is not None else ZeroLoad()
    for name, ld in (("force", force), ("moment", moment)):
        if not isinstance(ld, Load):
            raise InputError(name, f"expected a kneedyn load (RectangularPulse, ExpSinePulse, TabulatedLoad), got {type(ld).__name__}.")
    loads = tuple(loads)
    for k, ld in enumerate(loads):
        if not isinstance(ld, BodyLoad):
            raise InputError(f"loads.{k}", f"expected a kneedyn.BodyLoad, got {type(ld).__name__}.")
    return model.elements((paper_force(force), paper_moment(moment), *loads))


def prepare(el: Elements, settings: SolverSettings) -> tuple[System, np.ndarray, np.ndarray]:
    """What the compiled steppers take for a run of ``el``: its compiled tables, its start
    vector and its Newton floors (:func:`newton_floors`), after the checks of the run's settings
    against its model."""
    names = [ld.name for ld in el.loads]
    if len(set(names)) != len(names):
        raise InputError("loads", f"load names must be unique (F_ext and M_ext are the paper's force and moment), got {names}.")
    flex0 = math.degrees(el.bodies[0].pose[2]) - 180.0
    if settings.stop_flexion_deg is not None and settings.stop_flexion_deg >= flex0:
        raise InputError("stop_flexion", f"the flexion limit {settings.stop_flexion_deg:g} deg is not below the starting "
                         f"flexion {flex0:.2f} deg: the run would stop at once (the limit ends an extension).")
    S = build_system(el)
    check_columns(el)
    z0 = el.start_vector()
    return S, z0, newton_floors(settings.newton, S, z0, settings.dt)


def alpha_stop(settings: SolverSettings) -> float:
    """The tibial angle [rad] of the flexion limit (-inf: none)."""
    return math.pi + math.radians(settings.stop_flexion_deg) if settings.stop_flexion_deg is not None else -np.inf


def row_arrays(S: System, rows: int, nf: int, nl: int) -> tuple[np.ndarray, ...]:
    """The steppers' outputs for ``rows`` rows, zeroed: Z (unknowns), V, A (coordinates), LF, LL,
    LR (force elements), IT, LD (loads), WE, and EV for the contact events."""
    n, nq = S.kind.shape[0], S.nq
    return (np.zeros((rows, n)), np.zeros((rows, nq)), np.zeros((rows, nq)), np.zeros((rows, nf)), np.zeros((rows, nf)),
            np.zeros((rows, nf)), np.zeros(rows, dtype=np.int64), np.zeros((rows, nl)), np.zeros(rows),
            np.zeros((EVENT_CAPACITY if S.has_unilateral else 0, len(EVENT_FIELDS))))


def integrate_elements(el: Elements, *, settings: SolverSettings = SolverSettings()) -> RawRun:
    """Run the compiled stepper on any element tables (body 0's angle is the flexion angle).

    The paper's force and moment are the loads named ``F_ext`` and ``M_ext`` (no load if absent).
    """
    S, z0, atol = prepare(el, settings)
    by_name = {ld.name: ld.history for ld in el.loads}
    force, moment = by_name.get("F_ext", ZeroLoad()), by_name.get("M_ext", ZeroLoad())
    if settings.adaptive:
        return _integrate_adaptive(el, S, z0, atol, settings, force, moment)
    nsteps, dt, newton = settings.steps, settings.dt, settings.newton
    Z, V, A, LF, LL, LR, IT, LD, WE, EV = row_arrays(S, nsteps + 1, len(el.forces), len(el.loads))
    i_angle = el.flexion_index()
    kernel = fixed_stepper(S, settings.genalpha)
    kind = ("fixed, with contact events" if S.has_unilateral else "fixed") + (", generalized-alpha" if settings.genalpha else "")
    t_wall = time.perf_counter()
    events = _newmark.EVENT_CODE if S.has_unilateral else ()
    with compile_notice(kernel, kind, events):  # announced before the work space's compile, the first of a run
        W = new_work(S, z0, len(el.forces), len(el.loads))  # the run's work space, held here while the stepper borrows it
        if settings.genalpha:
            W.ga[:] = generalized_alpha(settings.rho_inf)
        code, last, fail_step, info, turn_row, nev = call_kernel(
            kernel, S, W, float(dt), nsteps, i_angle, alpha_stop(settings), bool(settings.stop_at_turning_point),
            math.radians(settings.turning_tolerance_deg), bool(settings.unilateral),
            float(newton.rtol), atol, int(newton.max_iter), Z, V, A, LF, LL, LR, IT, LD, WE, EV,
        )
    wall = time.perf_counter() - t_wall
    status = stop_status(el, code, info)
    rows = last + 1
    _zero_within_floor(S, Z[:rows], atol)
    message = run_message(el, settings, status, last, fail_step, info, math.degrees(Z[last, i_angle]) - 180.0)
    return RawRun(el, S, force, moment, settings.describe(), tuple(el.bodies[0].pose), status, rows, int(turn_row), message,
                  wall, Z[:rows], V[:rows], LF[:rows], LL[:rows], LR[:rows], IT[:rows], LD[:rows], WE[:rows],
                  EV[: min(nev, EV.shape[0])].copy())


#: the knee's profiles (the names :meth:`kneedyn.KneeModel.elements` gives them) whose domain has
#: a status of its own; a contact point leaving any other profile's is Status.CONTACT_DOMAIN
PROFILE_DOMAIN = {"femur": Status.FEMUR_DOMAIN, "tibia": Status.TIBIA_DOMAIN, "trochlea": Status.TROCHLEA_DOMAIN,
                  "patella": Status.PATELLA_DOMAIN}


def domain_exit(el: Elements, info: float) -> tuple[Status, str]:
    """The status and the sentence of a run whose contact point left its profile's domain: the
    kernels report the pair c and side (0: its femoral profile, 1: the other) as info = 2 c +
    side (:func:`kneedyn.solve.newmark.check_stops`), named here from the model's elements."""
    c, side = divmod(int(info), 2)
    pair = el.contacts[c]
    profile = el.profiles[pair.profiles[side]].name
    status = PROFILE_DOMAIN.get(profile, Status.CONTACT_DOMAIN)
    if status != Status.CONTACT_DOMAIN:
        return status, DESCRIPTION[status]
    return status, f"the contact point of pair {pair.name!r} on profile {profile!r} left that profile's domain"


def stop_status(el: Elements, code: int, info: float) -> Status:
    """The :class:`Status` of a kernel's stop ``code`` (a domain's named by :func:`domain_exit`)."""
    return domain_exit(el, info)[0] if code == Status.CONTACT_DOMAIN else Status(code)


def _zero_within_floor(S: System, Z: np.ndarray, atol: np.ndarray) -> None:
    """A rigid-unilateral pair's N in [-floor, 0) -> 0 (in place): Newton leaves N within its
    floor (``atol``) of 0 on an open pair and at a located lift-off; a unilateral contact never
    reports tension. A larger pull stays as it is (an event the stepper missed)."""
    for k in range(S.ct_law.shape[0]):
        if S.ct_law[k] == ContactLaw.RIGID_UNILATERAL and S.ct_z[k] >= 0:
            iz = int(S.ct_z[k])
            col = Z[:, iz]
            col[(col < 0.0) & (col >= -atol[iz])] = 0.0


def run_message(el: Elements, settings: SolverSettings, status: Status, last: int, fail_step: int, info: float,
                flex_last: float) -> str:
    """The sentence for a fixed-step run of ``el`` that ended with ``status`` at row ``last``
    (the stepper's failing step and its ``info``; ``flex_last`` [deg], the last row's flexion)."""
    dt = settings.dt
    message = _message(status, last * dt, flex_last, last + 1, fail_step, dt, info, settings.stop_flexion_deg,
                       domain_exit(el, info)[1] if status.at_model_limit else "")
    crushed = [c for c in el.contacts if c.law == ContactLaw.ELASTIC_FOUNDATION_LOG]
    if status.is_error and crushed:
        message += (f" A log elastic foundation has no force once the penetration reaches its layer's thickness "
                    f"({', '.join(f'{c.name}: h = {c.params[1]:g} m' for c in crushed)}): if the last rows approach it, "
                    f"the layer was crushed; give it a larger thickness or modulus.")
    return message


def integrate_batch(runs: Sequence[tuple[System, np.ndarray, np.ndarray]], settings: SolverSettings,
                    elements: Sequence[Elements] | None = None) -> np.ndarray | None:
    """Runs of one model structure, each ``(S, z0, atol)`` from :func:`prepare`, with the fixed
    stepper in one compiled call (:func:`kneedyn.solve.batch.newmark_batch`).

    Returns (runs, :data:`~kneedyn.solve.batch.HEAD` + summary) floats: each run's status code,
    last row, failing step, info, turning row, events, turning time and flexion, then its
    :func:`~kneedyn.solve.summary.summary_vector`; the same values as one :func:`integrate_elements`
    per run. None when the runs' tables differ in shape (models of other structures: run them one by one).
    ``elements``: each run's, which name a contact point's leaving its profile's domain
    (:func:`stop_status`); without them such a stop is Status.CONTACT_DOMAIN, info 2 c + side.
    The summary's contact force (peak_N, min_N) is the first pair's N, as :attr:`RawRun.nforce`.
    """
    from .model.assembly import stack_systems
    from .solve.batch import HEAD, batch_stepper
    from .solve.summary import summary_width

    if settings.adaptive or settings.genalpha:
        raise ValueError("integrate_batch runs the fixed-step paper's rule; adaptive and generalized-alpha runs go "
                         "through integrate_elements")
    S0 = runs[0][0]
    B = stack_systems([S for S, _, _ in runs])
    if B is None:
        return None
    nf, nl = S0.fe_law.shape[0], S0.ld_kind.shape[0]
    if S0.ct_z.shape[0] == 0 or S0.ct_z[0] < 0:
        raise ValueError("integrate_batch summarizes the first contact pair's force: the runs need a pair with a force unknown")
    Z0 = np.array([z0 for _, z0, _ in runs])
    ATOL = np.array([atol for _, _, atol in runs])
    nsteps, dt, newton = settings.steps, settings.dt, settings.newton
    m = nsteps + 1
    OUT = np.zeros((len(runs), len(HEAD) + summary_width(nf)))
    # the first rotation among the unknowns: body 0's, the flexing body of every model a batch runs
    # (Elements.flexion_index, which the one-by-one runs use, says the same for them)
    i_angle = int(np.flatnonzero(S0.kind[: S0.nq] == int(Unknown.ANGLE))[0])
    kernel = batch_stepper(B)
    events = _newmark.EVENT_CODE if S0.has_unilateral else ()
    with compile_notice(kernel, "batch, with contact events" if events else "batch", events):
        call_kernel(kernel, B, Z0, ATOL, float(dt), nsteps, i_angle, alpha_stop(settings), bool(settings.stop_at_turning_point),
               math.radians(settings.turning_tolerance_deg), bool(settings.unilateral), float(newton.rtol),
               int(newton.max_iter), (np.arange(m) * dt).reshape(m, 1), np.zeros((m, 1)),
               *row_arrays(S0, m, nf, nl), OUT)
    for el, o in zip(elements or (), OUT):
        o[0] = int(stop_status(el, int(o[0]), o[3]))
    return OUT


def _integrate_adaptive(el: Elements, S: System, z0: np.ndarray, atol: np.ndarray, settings: SolverSettings, force: Load,
                        moment: Load) -> RawRun:
    """:func:`integrate_elements` with error-controlled steps (:func:`kneedyn.solve.adaptive.adaptive_run`)."""
    newton, h0 = settings.newton, settings.dt
    n, nq, nf, nl = S.kind.shape[0], S.nq, len(el.forces), len(el.loads)
    stop_flexion_deg = settings.stop_flexion_deg
    h_max = settings.t_end if settings.max_step is None else min(settings.max_step, settings.t_end)
    i_angle = el.flexion_index()
    rows = min(max(1024, int(4 * settings.t_end / h0)), 1 << 20)  # enough for most runs; doubled and rerun when not
    t_wall = time.perf_counter()
    while True:
        T = np.zeros(rows)
        Z, V, A, LF, LL, LR, IT, LD, WE, EV = row_arrays(S, rows, nf, nl)
        ST = np.zeros(len(STAT_FIELDS))
        kernel = adaptive_stepper(S)
        events = _adaptive.EVENT_CODE if S.has_unilateral else ()
        with compile_notice(kernel, "adaptive, with contact events" if events else "adaptive", events):
            W = new_work(S, z0, nf, nl)  # held here while the stepper borrows it
            code, last, info, turn_row, nev = call_kernel(
                kernel, S, W, float(settings.t_end), float(h0), float(settings.min_step), float(h_max), float(settings.tol),
                np.array(CONTROL, dtype=np.float64), np.ones(nq), i_angle,
                alpha_stop(settings), bool(settings.stop_at_turning_point), math.radians(settings.turning_tolerance_deg),
                bool(settings.unilateral), float(newton.rtol), atol, int(newton.max_iter),
                T, Z, V, A, LF, LL, LR, IT, LD, WE, EV, ST)
        if code != FULL:
            break
        if rows >= MAX_STEPS:  # the rows computed so far are kept
            code = int(Status.ROW_LIMIT)
            break
        rows = min(2 * rows, MAX_STEPS)
    wall = time.perf_counter() - t_wall
    status = stop_status(el, code, info)
    stats = dict(zip(STAT_FIELDS, (float(x) for x in ST)))
    for key in ("accepted", "rejected", "rejected_iterations"):
        stats[key] = int(stats[key])
    k = last + 1
    T, Z, V, A, LF, LL, LR, IT, LD, WE = T[:k], Z[:k], V[:k], A[:k], LF[:k], LL[:k], LR[:k], IT[:k], LD[:k], WE[:k]
    _zero_within_floor(S, Z, atol)
    message = _message_adaptive(status, float(T[-1]), math.degrees(Z[-1, i_angle]) - 180.0, k, stats["time_s"], info,
                                stop_flexion_deg, domain_exit(el, info)[1] if status.at_model_limit else "")
    described = settings.describe()
    described["adaptive"]["steps"] = stats
    turning_time = float(T[turn_row]) if turn_row >= 0 else None
    if settings.output_dt is not None:  # the uniform grid, by the steps' own interpolant
        t_out = np.arange(int(math.floor(T[-1] / settings.output_dt * (1 + 1e-12))) + 1) * settings.output_dt
        if t_out[-1] < T[-1]:
            t_out = np.append(t_out, T[-1])
        m = t_out.size
        Zo, Vo, Ao = np.zeros((m, n)), np.zeros((m, nq)), np.zeros((m, nq))
        LFo, LLo, LRo, LDo = np.zeros((m, nf)), np.zeros((m, nf)), np.zeros((m, nf)), np.zeros((m, nl))
        resample(S, np.ascontiguousarray(T), np.ascontiguousarray(Z), np.ascontiguousarray(V), np.ascontiguousarray(A),
                 t_out, Zo, Vo, Ao, LFo, LLo, LRo, LDo)
        # the iterations of the steps each row closes; the work by the trapezoidal rule on the grid
        done = np.concatenate(([0], np.cumsum(IT)))[np.searchsorted(T, t_out, side="right")]
        IT_o = np.diff(done, prepend=0).astype(np.int64)
        turn_out = int(np.argmin(np.abs(t_out - turning_time))) if turning_time is not None else -1
        T, Z, V, A, LF, LL, LR, IT, LD, WE = t_out, Zo, Vo, Ao, LFo, LLo, LRo, IT_o, LDo, np.full(m, np.nan)
        turn_row = turn_out
    run = RawRun(el, S, force, moment, described, tuple(el.bodies[0].pose), status, T.size, int(turn_row), message,
                 wall, Z, V, LF, LL, LR, IT, LD, WE, EV[: min(nev, EV.shape[0])].copy(), T=T)
    return run


def _message_adaptive(status: Status, t_last: float, flex_last: float, n_rows: int, t_fail: float, info: float,
                      stop_flexion: float | None, domain: str = "") -> str:
    base = DESCRIPTION[status]
    if status.completed:
        return _completed_message(status, f"{t_last:.6f}", flex_last, stop_flexion)
    if status == Status.NEWTON_FAILED:
        return (f"Newton-Raphson did not converge near t = {t_fail:.6f} s (a step could not be shortened further, "
                f"or a step to a contact event or the flexion limit failed), largest residual {info:.3g}; the {n_rows} "
                f"rows before it are kept.")
    if status == Status.CONTACT_TENSION:
        return (f"The contact would have to pull at t = {t_fail:.6f} s (N = {info:.3g} N) and unilateral contact was "
                f"requested; the {n_rows} rows before it are kept.")
    if status.at_model_limit:
        return _domain_message(domain or base, f"{t_fail:.6f}", n_rows)
    return f"The run stopped near t = {t_fail:.6f} s: {base}; the {n_rows} rows before it are kept."


#: the largest omega_max dt the documented accuracy allows: 31 steps per period of the stiffest
#: mode, where the average-acceleration rule's period error (omega dt)^2 / 12 is 0.33 % (the paper
#: case runs at 0.038)
OMEGA_DT_LIMIT = 0.2


def highest_frequency(S: System, z: np.ndarray, v: np.ndarray, mags: np.ndarray, state: RunState | None = None) -> float:
    """The highest natural frequency [rad/s] of the model linearized at state (z, v) under body
    load magnitudes ``mags`` (a follower force's stiffness enters), with the contact modes and
    memories of ``state`` (:class:`~kneedyn.model.assembly.RunState`; None: the start's, every
    pair in contact).

    The finite eigenvalues of K x = omega^2 B x, with K = dR/dz the assembly's tangent (its
    multipliers' geometric stiffness included) and B the mass matrix bordered by zeros for the
    multipliers and contact abscissae: the constrained system's vibration modes, exact at an
    equilibrium (tested against the minimal-coordinate reference there) and an estimate away
    from it. Damping is left out (undamped frequencies); :func:`finite_eigenvalues` solves the pencil.
    """
    K = tangent(S, z, v, mags, state)
    if not np.all(np.isfinite(K)):
        return float("nan")
    try:
        with np.errstate(all="ignore"):
            w2 = finite_eigenvalues(K, S.mass[: S.nq])
    except (np.linalg.LinAlgError, ValueError):  # the check is advice: it never stops a result
        return float("nan")
    w2 = w2[np.isfinite(w2)]
    return float(np.sqrt(np.abs(w2)).max()) if w2.size else 0.0


def tangent(S: System, z: np.ndarray, v: np.ndarray, mags: np.ndarray, state: RunState | None = None) -> np.ndarray:
    """K = dR/dz, the assembly's tangent at state (z, v) under body load magnitudes ``mags``, with
    the contact modes and memories of ``state`` (None: the start's), as :func:`highest_frequency`
    linearizes the model."""
    n, nq, nf = z.shape[0], S.nq, S.fe_law.shape[0]
    R, K, C, Q = np.zeros(n), np.zeros((n, n)), np.zeros((n, nq)), np.zeros(nq)
    f, L, Ld = np.zeros(nf), np.zeros(nf), np.zeros(nf)
    assemble(S, state if state is not None else run_state(S), np.ascontiguousarray(z, dtype=np.float64),
             np.ascontiguousarray(v, dtype=np.float64), np.zeros(nq), np.ascontiguousarray(mags, dtype=np.float64), R, K,
             C, Q, np.zeros((nq // 3, 2)), f, L, Ld)
    return K


#: in :func:`reduced_pencil`: the least singular value, relative to the largest, of a matrix whose
#: rank the structure fixes (its rows or columns scaled to unit length), below which that rank is
#: not clear
_GAP = 1e-8


def finite_eigenvalues(K: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """The finite eigenvalues lambda of K x = lambda B x, B = diag(mass, 0): the first ``mass.size``
    unknowns are the bodies' coordinates, the others algebraic (multipliers, contact abscissae).

    Those of the pencil reduced to the coordinates the constraints leave free
    (:func:`reduced_pencil`), a standard problem for numpy. Where the reduction's ranks are not
    clear, the QZ algorithm solves the whole pencil (``scipy.linalg.eigvals``: a warm ``kneedyn
    run`` imports SciPy only then). The two agree to round-off (tests/integration/test_stiffness.py,
    every preset).
    """
    reduced = reduced_pencil(K, mass)
    if reduced is not None:
        return np.linalg.eigvals(np.linalg.solve(reduced[1], reduced[0]))
    import scipy.linalg

    nq = mass.shape[0]
    B = np.zeros_like(K)
    B[np.arange(nq), np.arange(nq)] = mass
    return scipy.linalg.eigvals(K, B)


def reduced_pencil(K: np.ndarray, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The pencil (A_r, M_r) whose eigenvalues are the finite ones of K x = lambda diag(mass, 0) x,
    or None where a rank it needs is not clear.

    Exact, by orthogonal transformations and elimination. With K = [[A, E], [F, D]] (the
    coordinates q first, then the algebraic unknowns y), the structure splits y: the unknowns
    the algebraic rows hold (abscissae, a compliant contact's force, an open pair's multiplier),
    y_a, whose columns of D are not zero, and the multipliers of closed constraints, y_b, whose
    columns are. With D_a U^-1 = Q [R; 0] (U the diagonal of its columns' lengths): the first
    rows of Q^T (F q + D_a y_a) = 0 give y_a = -U^-1 R^-1 (Q^T F)_1 q, the others are constraints
    on the coordinates alone, G q = 0 with G = (Q^T F)_2. What is left,
    (A_s - lambda M) q + E_b y_b = 0 with A_s = A - E_a U^-1 R^-1 (Q^T F)_1, holds with q = N w (N a
    basis of G's null space) on the rows W that annihilate E_b: (A_r, M_r) = (W A_s N, W M N).
    Every eigenvector of the whole has q != 0 (else y vanishes too), so the finite eigenvalues
    are the same. Not clear (None): R, G or E_b short of full rank (:data:`_GAP`), or M_r near
    singular.
    """
    nq = mass.shape[0]
    M = np.diag(mass)
    A, E, F, D = K[:nq, :nq], K[:nq, nq:], K[nq:, :nq], K[nq:, nq:]
    if D.shape[0] == 0:
        return _solvable(A, M)
    held = ~np.any(D != 0.0, axis=0)
    Da, Ea, Eb = D[:, ~held], E[:, ~held], E[:, held]
    ra = Da.shape[1]
    unit = np.linalg.norm(Da, axis=0)
    Q, R = np.linalg.qr(Da / unit, mode="complete")
    QF = Q.T @ F
    A_s = A
    if ra:
        sr = np.linalg.svd(R[:ra], compute_uv=False)
        if sr[-1] <= _GAP * sr[0]:
            return None
        A_s = A - (Ea / unit) @ np.linalg.solve(R[:ra], QF[:ra])
    G = QF[ra:]
    c = G.shape[0]
    if c == 0:
        return _solvable(A_s, M)
    rows, cols = np.linalg.norm(G, axis=1), np.linalg.norm(Eb, axis=0)
    if c >= nq or not (rows.all() and cols.all()):
        return None
    _, sg, Gt = np.linalg.svd(G / rows[:, None])
    W, se, _ = np.linalg.svd(Eb / cols)
    if sg[-1] <= _GAP * sg[0] or se[-1] <= _GAP * se[0]:
        return None
    N, Wl = Gt[c:].T, W[:, c:].T
    return _solvable(Wl @ A_s @ N, Wl @ M @ N)


def _solvable(Ar: np.ndarray, Mr: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The pencil, if its mass matrix is far from singular (a standard problem), else None."""
    return (Ar, Mr) if np.linalg.cond(Mr) < 1.0 / _GAP else None


def newton_floors(newton: NewtonSettings, S: System, z0: np.ndarray, dt: float) -> np.ndarray:
    """The Newton floor of each unknown: the configured one, or, for the multipliers (contact
    forces), the round-off of the inertia term if that is larger.

    M q'' is evaluated as M 4/dt^2 (q - q_n) - ...: its round-off in the translational rows,
    about eps 4/dt^2 M |x|, is the smallest change of a contact force a Newton increment can
    resolve. It grows as 1/dt^2: 16 eps (a margin over the accumulated round-off) gives 6e-7 N
    at the paper's dt = 1e-4 s, below its 1e-6 N floor (results unchanged), and 7e-4 N at
    dt = 3e-6 s, where the fixed floor never converged (the paper case failed at step 392).
    """
    atol = newton.atol(S.kind)
    position = S.kind[: S.nq] == int(Unknown.LENGTH)  # the translations carry the contact force
    scale = max(float(np.abs(z0[: S.nq][position]).max()), 1e-3)
    roundoff = 16.0 * np.finfo(float).eps * 4.0 / dt**2 * float(S.mass[: S.nq][position].max()) * scale
    force = S.kind == int(Unknown.FORCE)
    atol[force] = np.maximum(atol[force], roundoff)
    return atol


def _completed_message(status: Status, t_text: str, flex_last: float, stop_flexion: float | None) -> str:
    """The sentence for a run that stopped as asked (the end time, the flexion limit, the turning point)."""
    base = DESCRIPTION[status]
    if status == Status.FLEXION_LIMIT:
        return f"The run {base} of {stop_flexion:g} deg at t = {t_text} s."
    if status == Status.TURNING_POINT:
        return f"The run {base} at t = {t_text} s, flexion {flex_last:.2f} deg."
    return f"The run {base} at t = {t_text} s."


def _message(status: Status, t_last: float, flex_last: float, n_rows: int, fail_step: int, dt: float, info: float,
             stop_flexion: float | None, domain: str = "") -> str:
    base = DESCRIPTION[status]
    d = max(4, math.ceil(-math.log10(dt) - 1e-9))  # enough digits to locate the step
    if status.completed:
        return _completed_message(status, f"{t_last:.{d}f}", flex_last, stop_flexion)
    t_fail = fail_step * dt
    if status == Status.NEWTON_FAILED:
        return (f"Newton-Raphson did not converge at step {fail_step} (t = {t_fail:.{d}f} s), "
                f"largest residual {info:.3g}; the {n_rows} rows before it are kept.")
    if status == Status.CONTACT_TENSION:
        return (f"The contact would have to pull at step {fail_step} (t = {t_fail:.{d}f} s, N = {info:.3g} N) and "
                f"unilateral contact was requested; the {n_rows} rows before it are kept.")
    if status.at_model_limit:
        return _domain_message(domain or base, f"{t_fail:.{d}f}", n_rows)
    return f"The run stopped at step {fail_step} (t = {t_fail:.{d}f} s): {base}; the {n_rows} rows before it are kept."


def _domain_message(base: str, t_text: str, n_rows: int) -> str:
    """A run that ended where a profile's data end (not an error: the rows before are valid)."""
    return (f"The run ended at t = {t_text} s, before its end time, because {base}: the profile's digitized data end "
            f"there, so the model cannot go further (not a numerical failure); the {n_rows} rows up to it are valid. "
            "The paper's runs stop there too; --stop-at-turning ends an extension at its turning point instead.")
