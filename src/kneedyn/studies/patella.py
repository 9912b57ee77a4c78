"""Studies of the three-body knee (a model with a patella, e.g. the ``knee-with-patella`` preset).

- :func:`quasi_static`: the knee held at a series of flexion angles under a steady quadriceps
  force. Each angle is an equilibrium of the same assembly the stepper solves (its residual at
  rest: no velocity, no acceleration), with the tibia's flexion prescribed and the moment that
  holds it there an unknown. Out come the patellar tendon's angle, its moment arm about the
  tibiofemoral contact, the tendon-to-quadriceps force ratio and the effective quadriceps moment
  arm, which in vivo studies report against flexion (docs/preset-patella.md).
- :func:`kick`: impulsive quadriceps pulses (Tumer & Engin 1993's "kick"): the transient peak of
  the patellofemoral contact force against the pulse's amplitude and duration.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..errors import InputError, KneedynError
from ..model.assembly import Unknown, assemble, build_system, element_state, run_state
from ..model.knee import KneeModel
from ..model.loads import RectangularPulse, TabulatedLoad, ZeroLoad, paper_force, paper_moment
from ..solve.result import build_table


def _require_patella(model: KneeModel) -> None:
    if model.patella is None:
        raise InputError("model", f"the model {model.name!r} has no patella; this study needs one (--preset knee-with-patella).")


def _held(value: float) -> TabulatedLoad:
    return TabulatedLoad((0.0, 1.0), (value, value), outside="hold")


def quasi_static(model: KneeModel, flexion_deg: Sequence[float], quadriceps_N: float = 500.0, *,
                 tol: float = 1e-9, tibial_force_N: float = 0.0) -> pd.DataFrame:
    """Equilibria of ``model`` at each flexion [deg] under a quadriceps force [N].

    Unknowns: every coordinate and contact unknown of the assembly and the moment M_hold [N m]
    on the tibia (positive extends, the paper's convention) that holds the flexion; equations:
    the assembly's residual at rest and theta_tibia = 180 deg + flexion. The angles are solved in
    the order given, each from the previous solution (the first from the starting pose, the
    quadriceps force raised in ten steps). Returns one row per angle: the result columns of a run
    (``PT_angle``, ``PT_moment_arm``, ``PT_quad_ratio``, ``quad_moment_arm``, forces, poses) plus
    ``M_hold`` [N m] and ``residual`` (the largest equation residual). ``tibial_force_N`` [N]: a
    steady force on the tibia perpendicular to its axis through its centre of mass, positive
    anterior (the paper's F_e), as in a drawer test (:func:`drawer`).
    """
    _require_patella(model)
    if not (math.isfinite(quadriceps_N) and quadriceps_N > 0.0):
        raise InputError("quadriceps", f"the quadriceps force must be a positive number of newtons, got {quadriceps_N}.")
    flexion_deg = [float(f) for f in flexion_deg]
    if not flexion_deg or not all(math.isfinite(f) for f in flexion_deg):
        raise InputError("flexion", "give at least one finite flexion angle in degrees.")
    drive = (paper_force(ZeroLoad()), paper_moment(_held(0.0)), model.quadriceps(_held(quadriceps_N)))
    el = model.elements(drive)
    S = build_system(el)
    n, nq, nf = S.kind.shape[0], S.nq, len(el.forces)
    R, K, C, Q = np.zeros(n), np.zeros((n, n)), np.zeros((n, nq)), np.zeros(nq)
    cs, f, L, Ld = np.zeros((nq // 3, 2)), np.zeros(nf), np.zeros(nf), np.zeros(nf)
    zero = np.zeros(nq)
    mags = np.zeros(len(el.loads))
    # each driving load's place in the tables, looked up by the load (not a literal position)
    i_force, i_moment, i_quad = (el.loads.index(ld) for ld in drive)
    i_angle = el.flexion_index()

    def residual(z: np.ndarray, moment: float, quad: float, target: float):
        mags[:] = 0.0
        mags[i_force] = tibial_force_N
        mags[i_moment] = moment
        mags[i_quad] = quad
        assemble(S, run_state(S), z, zero, zero, mags, R, K, C, Q, cs, f, L, Ld)
        return R.copy(), K.copy()

    def unit_moment_column(z: np.ndarray, quad: float) -> np.ndarray:
        r1, _ = residual(z, 1.0, quad, 0.0)
        r0, _ = residual(z, 0.0, quad, 0.0)
        return r1 - r0  # the residual is linear in the moment's magnitude

    x = np.append(el.start_vector(), 0.0)
    moment_column = unit_moment_column(x[:n], quadriceps_N)  # constant: a moment on the tibia

    def solve(x0: np.ndarray, quad: float, target: float) -> np.ndarray:
        def fun(x):
            z, m = x[:n], x[n]
            r, k = residual(z, m, quad, target)
            F = np.append(r, z[i_angle] - target)
            J = np.zeros((n + 1, n + 1))
            J[:n, :n] = k
            J[:n, n] = moment_column
            J[n, i_angle] = 1.0
            return F, J

        # Levenberg-Marquardt on scaled rows and unknowns (the rows mix newtons, newton-metres and
        # metres; the unknowns metres, radians and newtons): at the start every ligament is slack
        # and the compliant contact just touches, so the tangent is singular there and a plain
        # Newton step is not defined
        scale = {int(Unknown.FORCE): max(quad, 1.0), int(Unknown.ANGLE): 1.0}
        xs = np.append([scale.get(int(k), 0.01) for k in S.kind], 0.05 * max(quad, 1.0))
        x = x0.copy()
        F, J = fun(x)
        w = 1.0 / np.maximum(np.abs(J * xs).max(axis=1), 1e-300)
        merit = float(np.sum((w * F) ** 2))
        mu = 1e-3
        for _ in range(500):
            A = (J * xs) * w[:, None]
            g = A.T @ (w * F)
            H = A.T @ A
            dx = -np.linalg.solve(H + mu * np.diag(np.maximum(np.diag(H), 1e-12)), g) * xs
            Ft, Jt = fun(x + dx)
            mt = float(np.sum((w * Ft) ** 2))
            if np.isfinite(mt) and mt < merit:
                x, F, J, merit = x + dx, Ft, Jt, mt
                mu = max(mu / 3.0, 1e-12)
                if merit < 1e-28 or np.max(np.abs(dx / xs)) < 1e-15:
                    break
            else:
                mu *= 4.0
                if mu > 1e12:
                    break
        err = float(np.max(np.abs(w * F)))
        if not np.isfinite(err) or err > tol:
            raise KneedynError(f"no equilibrium found at flexion {math.degrees(target) - 180.0:.2f} deg under "
                               f"{quad:g} N of quadriceps force (largest relative residual {err:.3g}).")
        return x

    start = x[2]
    for quad in np.linspace(quadriceps_N / 10.0, quadriceps_N, 10):
        x = solve(x, float(quad), start)
    rows = []
    for flex in flexion_deg:
        target = math.radians(180.0 + flex)
        # walk to the angle in steps of at most 5 deg, each from the last equilibrium
        steps = max(1, int(math.ceil(abs(math.degrees(target - x[2])) / 5.0)))
        for a in np.linspace(x[2], target, steps + 1)[1:]:
            x = solve(x, quadriceps_N, float(a))
        r, _ = residual(x[:n], x[n], quadriceps_N, target)
        rows.append((x.copy(), float(np.max(np.abs(r)))))
    Z = np.array([x[:n] for x, _ in rows])
    m = len(rows)
    LF, LL, LR = np.zeros((m, nf)), np.zeros((m, nf)), np.zeros((m, nf))
    for k in range(m):
        element_state(S, Z[k, :nq].copy(), np.zeros(nq), cs, f, L, Ld)
        LF[k], LL[k] = f, L
    LD = np.tile([tibial_force_N, 0.0, quadriceps_N], (m, 1))
    LD[:, 1] = [x[n] for x, _ in rows]
    table = build_table(el, S, np.zeros(m), Z, np.zeros((m, nq)), LF, LL, LR, np.zeros(m, dtype=np.int64), LD, np.zeros(m))
    # one block (copy) before the inserts: a knee of many ligaments has hundreds of columns
    table = table.drop(columns=["time", "KE", "W_ext", "iterations", "E_contact"], errors="ignore").copy()
    table.insert(0, "flexion_target", flexion_deg)
    table["M_hold"] = LD[:, 1]
    table["residual"] = [r for _, r in rows]
    table["in_domain"] = contact_in_domain(model, table).astype(np.int64)
    return table


def contact_in_domain(model: KneeModel, table: pd.DataFrame) -> np.ndarray:
    """Per row: every contact abscissa lies on its profile's domain (the quasi-static solver does
    not stop at a domain's end, as the stepper does: outside it the polynomials are extrapolated)."""
    pairs = [("xc", model.femur_profile), ("xpc", model.tibia_profile)]
    if model.patella is not None:
        pairs += [("uc_pf", model.patella.trochlea), ("xpc_pf", model.patella.profile)]
    ok = np.ones(len(table), dtype=bool)
    for col, prof in pairs:
        if col in table:
            lo, hi = prof.domain
            ok &= ((table[col] >= lo) & (table[col] <= hi)).to_numpy()
    return ok


def drawer(model: KneeModel, flexion_deg: Sequence[float], force_N: float = 134.0, quadriceps_N: float = 10.0) -> pd.DataFrame:
    """An anterior drawer at each flexion [deg]: the equilibria without and with an anterior force
    ``force_N`` [N] on the tibia (perpendicular to its axis), a small quadriceps tone
    ``quadriceps_N`` [N] keeping the patella seated, the flexion held by M_hold. With the flexion
    held, the two-profile knee keeps one degree of freedom, the sliding of the tibia along the
    femur, which the ligaments resist. Returns per flexion the tibia's anterior translation [m]
    (its centre of mass, along -x') and, per ligament group (a ligament's ``bundle``, else its
    name), the force before and with the push [N]."""
    base = quasi_static(model, flexion_deg, quadriceps_N)
    push = quasi_static(model, flexion_deg, quadriceps_N, tibial_force_N=force_N)
    a = np.radians(base["alpha"].to_numpy())
    d = push[["x0", "y0"]].to_numpy() - base[["x0", "y0"]].to_numpy()
    out = {"flexion": base["flexion"].to_numpy(), "force": np.full(len(base), float(force_N)),
           "anterior_translation": -(d[:, 0] * np.cos(a) + d[:, 1] * np.sin(a)),
           "in_domain": (base["in_domain"].to_numpy() & push["in_domain"].to_numpy())}
    groups: dict[str, list[str]] = {}
    for lig in model.ligaments:
        groups.setdefault(lig.bundle or lig.name, []).append(f"F_{lig.name}")
    for g, cols in groups.items():
        out[f"F_{g}_base"] = base[cols].sum(axis=1).to_numpy()
        out[f"F_{g}"] = push[cols].sum(axis=1).to_numpy()
    return pd.DataFrame(out)


#: units of the drawer table's fixed columns (the group forces are in N)
DRAWER_UNITS = {"flexion": "deg", "force": "N", "anterior_translation": "m", "in_domain": "1"}


#: units of the quasi-static table's own columns
QUASI_STATIC_UNITS = {"flexion_target": "deg", "M_hold": "N m", "residual": "1", "in_domain": "1"}


def kick(model: KneeModel, amplitudes: Sequence[float], durations: Sequence[float], *, t_end: float | None = None,
         dt: float | None = None) -> pd.DataFrame:
    """Rectangular quadriceps pulses of every amplitude [N] and duration [s]: the peaks of the
    patellofemoral contact force (and when), of the tendon force and of the tibiofemoral contact
    force, with the flexion reached, one row per pulse. ``t_end`` [s]: each run's length
    (default: the pulse's duration plus 0.02 s)."""
    from ..simulate import simulate
    from ..solve.result import SimulationFailed

    _require_patella(model)
    rows = []
    for a in amplitudes:
        for d in durations:
            end = t_end if t_end is not None else d + 0.02
            step = dt or model.recommended_dt or 1e-4
            end = round(end / step) * step
            try:
                res = simulate(model, loads=(model.quadriceps(RectangularPulse(float(a), float(d))),), t_end=end, dt=dt)
            except SimulationFailed as exc:
                res = exc.result
            t = res.table
            k = int(t["N_pf"].to_numpy().argmax())
            rows.append({
                "amplitude": float(a), "duration": float(d),
                "peak_N_pf": float(t["N_pf"].iloc[k]), "t_peak_N_pf": float(t["time"].iloc[k]),
                "peak_N_pf_per_quad": float(t["N_pf"].iloc[k]) / float(a),
                "peak_F_PT": float(t["F_PT"].max()), "peak_N": float(t["N"].max()),
                "end_flexion": float(t["flexion"].iloc[-1]), "status": res.metadata["status"],
            })
    return pd.DataFrame(rows)


#: units of the kick table's columns
KICK_UNITS = {"amplitude": "N", "duration": "s", "peak_N_pf": "N", "t_peak_N_pf": "s", "peak_N_pf_per_quad": "1",
              "peak_F_PT": "N", "peak_N": "N", "end_flexion": "deg", "status": ""}
