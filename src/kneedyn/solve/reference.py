"""Independent check: the same model in minimal coordinates, integrated by SciPy.

With q = (x_c, x'_c) the contact conditions fix the pose (tangents parallel, points
coincident): alpha(q) = pi + atan f1'(x_c) - atan f2'(x'_c) and r0(q) = rc(x_c) - T(alpha) r'c(x'_c).
The frictionless contact does no work on motions that keep contact, so Lagrange's equations in
q contain only the ligament and external loads:

    J^T diag(M, M, I) (J q'' + c(q, q')) = J^T Q(pose, t),   J = d(x0, y0, alpha)/dq,

with c the convective part of the pose acceleration. The 2-DOF ODE (plus the external work as a
fifth state) is integrated by :func:`scipy.integrate.solve_ivp` at tight tolerances; the contact
force follows from Newton's law along the contact normal, N = M r0'' . n - (F_lig + F_ext) . n.

Shared with the Newmark solver: the profiles, ligament law and load functions and the
generalized-force function of the model (physics lives once). Not shared: any of Newmark's
equations, its constraint residuals or its Jacobian.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from .._jit import jit
from ..errors import InputError, KneedynError
from ..model.assembly import applied_forces, element_state, load_forces, load_magnitudes
from ..model.contact import ContactLaw, contact_pose, damped_hertz_force, femoral_normal, hertz_force, restitution_beta
from ..model.knee import KneeModel
from ..model.loads import Load, ZeroLoad, paper_force, paper_moment
from ..model.profiles import poly_eval


@jit
def _rhs_core(S, t, y, out_acc, mags, Q, cs, force, length, rate, vel):
    """State derivative of (xc, xpc, xc', xpc', W) and the pose acceleration into out_acc.

    The applied generalized forces Q come from the model's own force elements and loads
    (:func:`kneedyn.model.assembly.applied_forces`); the contact enters only through the
    minimal coordinates.
    """
    c = S.prof_c
    pf = S.ct_prof[0, 0]
    pt = S.ct_prof[0, 1]
    nf = S.prof_n[pf]
    nt = S.prof_n[pt]
    xc, xpc, vxc, vxpc = y[0], y[1], y[2], y[3]
    f1, s1, k1, j1 = poly_eval(c, pf, nf, xc)
    f2, s2, k2, j2 = poly_eval(c, pt, nt, xpc)
    w1 = 1.0 + s1 * s1
    w2 = 1.0 + s2 * s2
    th1 = k1 / w1
    th2 = k2 / w2
    th1p = j1 / w1 - 2.0 * s1 * k1 * k1 / (w1 * w1)
    th2p = j2 / w2 - 2.0 * s2 * k2 * k2 / (w2 * w2)
    x0, y0, a = contact_pose(c, pf, nf, pt, nt, xc, xpc)  # the model's pose for these contact points
    ca = math.cos(a)
    sa = math.sin(a)
    rhx = xc - x0  # rho = T r'c, the tibial contact point relative to the centre of mass
    rhy = f1 - y0
    tax = ca - sa * s2  # tau = T (1, f2'), the tibial tangent in the femur frame
    tay = sa + ca * s2
    j00 = 1.0 + rhy * th1
    j10 = s1 - rhx * th1
    j20 = th1
    j01 = -rhy * th2 - tax
    j11 = rhx * th2 - tay
    j21 = -th2
    adot = j20 * vxc + j21 * vxpc
    # convective accelerations (q'' = 0)
    c_a = th1p * vxc * vxc - th2p * vxpc * vxpc
    # T'' rho = -rho ; T' v = R90 T v ; T (0, k2) = k2 (-sa, ca)
    bx = -rhx * adot * adot + (-rhy) * c_a + 2.0 * (-tay) * adot * vxpc + (-sa * k2) * vxpc * vxpc
    by = -rhy * adot * adot + rhx * c_a + 2.0 * tax * adot * vxpc + (ca * k2) * vxpc * vxpc
    c_x = 0.0 - bx
    c_y = k1 * vxc * vxc - by
    vx0 = j00 * vxc + j01 * vxpc
    vy0 = j10 * vxc + j11 * vxpc
    pose = np.empty(3)
    pose[0] = x0
    pose[1] = y0
    pose[2] = a
    vel[0] = vx0
    vel[1] = vy0
    vel[2] = adot
    load_magnitudes(S, t, mags)
    applied_forces(S, pose, vel, mags, Q, cs, force, length, rate)
    m0, m1, m2 = S.mass[0], S.mass[1], S.mass[2]
    # J^T M J q'' = J^T (Q - M c)
    r0 = Q[0] - m0 * c_x
    r1 = Q[1] - m1 * c_y
    r2 = Q[2] - m2 * c_a
    a11 = m0 * j00 * j00 + m1 * j10 * j10 + m2 * j20 * j20
    a12 = m0 * j00 * j01 + m1 * j10 * j11 + m2 * j20 * j21
    a22 = m0 * j01 * j01 + m1 * j11 * j11 + m2 * j21 * j21
    b1 = j00 * r0 + j10 * r1 + j20 * r2
    b2 = j01 * r0 + j11 * r1 + j21 * r2
    det = a11 * a22 - a12 * a12
    qa = (a22 * b1 - a12 * b2) / det
    qb = (a11 * b2 - a12 * b1) / det
    out_acc[0] = j00 * qa + j01 * qb + c_x
    out_acc[1] = j10 * qa + j11 * qb + c_y
    out_acc[2] = j20 * qa + j21 * qb + c_a
    dy = np.empty(5)
    dy[0] = vxc
    dy[1] = vxpc
    dy[2] = qa
    dy[3] = qb
    # external power: the body loads' generalized force (no ligaments, no gravity) . velocity
    power = 0.0
    Qe = np.zeros(3)
    load_forces(S, pose, mags, Qe, cs)
    for i in range(3):
        power += Qe[i] * vel[i]
    dy[4] = power
    return dy, x0, y0, a


@jit
def _rhs(t, y, S, mags, Q, cs, force, length, rate, vel):
    acc = np.zeros(3)
    return _rhs_core(S, t, y, acc, mags, Q, cs, force, length, rate, vel)[0]


def simulate_reference(
    model: KneeModel,
    force: Load | None = None,
    moment: Load | None = None,
    *,
    t_end: float = 0.6,
    t_eval: np.ndarray | None = None,
    loads: tuple = (),
    method: str = "DOP853",
    rtol: float = 1e-11,
    atol: float = 1e-13,
):
    """Integrate the minimal-coordinate equations from rest; returns a :class:`Result`.

    ``t_eval`` [s] are the output times (default: every 1e-4 s); output comes from the
    integrator's dense output. The integration restarts at every load breakpoint. ``loads``:
    further body loads, as for :func:`kneedyn.simulate`.
    """
    from .result import Result, build_table

    force = force if force is not None else ZeroLoad()
    moment = moment if moment is not None else ZeroLoad()
    loads = tuple(loads)
    el = model.elements((paper_force(force), paper_moment(moment), *loads))
    if len(el.bodies) != 1 or len(el.contacts) != 1:
        raise InputError("model", "the reference covers one body in contact with the femur.")
    if el.contacts[0].law != ContactLaw.RIGID:
        return _compliant_reference(model, el, t_end, t_eval, method, rtol, atol)
    from ..model.assembly import build_system

    S = build_system(el)
    nf, nl = len(el.forces), len(el.loads)
    work = (np.zeros(nl), np.zeros(3), np.zeros((1, 2)), np.zeros(nf), np.zeros(nf), np.zeros(nf), np.zeros(3))
    if t_eval is None:
        t_eval = np.arange(int(round(t_end / 1e-4)) + 1) * 1e-4
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = float(t_eval[-1])
    cuts = sorted({0.0, t_end, *[b for ld in el.loads for b in ld.history.breakpoints() if 0.0 < b < t_end]})
    y = np.array([model.start.femur_x, model.start.tibia_x, 0.0, 0.0, 0.0])
    states = np.empty((t_eval.size, 5))
    wall = time.perf_counter()
    nfev = 0
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(_rhs, (lo, hi), y, method=method, rtol=rtol, atol=atol, dense_output=True, args=(S, *work))
        if sol.status < 0:
            raise KneedynError(f"the reference integration failed at t = {sol.t[-1]:.6f} s: {sol.message}")
        nfev += sol.nfev
        sel = (t_eval >= lo) & (t_eval <= hi)
        states[sel] = sol.sol(t_eval[sel]).T
        y = sol.y[:, -1]
    wall = time.perf_counter() - wall
    n = t_eval.size
    Z = np.zeros((n, 6))
    V = np.zeros((n, 3))
    LF = np.zeros((n, nf))
    LL = np.zeros((n, nf))
    LR = np.zeros((n, nf))
    LD = np.zeros((n, nl))
    work_ext = states[:, 4]
    acc = np.zeros(3)
    mags, Q, cs, force_k, length_k, rate_k, vel = work
    c, pf = S.prof_c, int(S.ct_prof[0, 0])
    for k in range(n):
        _, x0, y0, a = _rhs_core(S, float(t_eval[k]), states[k], acc, mags, Q, cs, force_k, length_k, rate_k, vel)
        nx, ny, _, _ = femoral_normal(c, pf, int(S.prof_n[pf]), states[k, 0])
        # Newton's law along the contact normal: M r0'' . n = (F_lig + F_ext) . n + N
        nforce = S.mass[0] * (acc[0] * nx + acc[1] * ny) - (Q[0] * nx + Q[1] * ny)
        Z[k] = (x0, y0, a, nforce, states[k, 0], states[k, 1])
        V[k] = vel
        element_state(S, Z[k, :3].copy(), vel, cs, force_k, length_k, rate_k)  # with the lengthening rates
        LF[k] = force_k
        LL[k] = length_k
        LR[k] = rate_k
        LD[k] = mags
    table = build_table(el, S, t_eval, Z, V, LF, LL, LR, np.zeros(n, dtype=np.int64), LD, work_ext)
    meta = {
        "solver": {"method": f"minimal-coordinates-lagrange+{method}", "rtol": rtol, "atol": atol, "nfev": int(nfev)},
        "model": model.to_dict(),
        "status": "END_TIME",
        "message": f"reference integration to t = {t_end:.4f} s",
    }
    return Result(table=table, metadata=meta, wall_time=wall)


# ---------------------------------------------------------------- compliant contact

@jit
def _closest_points(S, x0, y0, a, guess):
    """The closest points (x_c, x'_c) of the two profiles at pose (x0, y0, a), by Newton's
    method from ``guess`` (overwritten): the separation along the femoral tangent vanishes and
    the tangents are parallel. Written here from the geometry, not from the assembly's rows."""
    c = S.prof_c
    pf = S.ct_prof[0, 0]
    pt = S.ct_prof[0, 1]
    nf = S.prof_n[pf]
    nt = S.prof_n[pt]
    ca = math.cos(a)
    sa = math.sin(a)
    xc = guess[0]
    xpc = guess[1]
    for _ in range(50):
        f1, s1, k1, _ = poly_eval(c, pf, nf, xc)
        f2, s2, k2, _ = poly_eval(c, pt, nt, xpc)
        dx = x0 + ca * xpc - sa * f2 - xc
        dy = y0 + sa * xpc + ca * f2 - f1
        tx = ca - sa * s2  # the tibial tangent T(a) (1, f2') in the femur frame
        ty = sa + ca * s2
        e1 = dx + s1 * dy
        e2 = s1 * tx - ty  # (1, f1') x (tx, ty) = 0: parallel tangents
        j11 = -1.0 - s1 * s1 + k1 * dy
        j12 = tx + s1 * ty
        j21 = k1 * tx
        j22 = s1 * (-sa * k2) - ca * k2
        det = j11 * j22 - j12 * j21
        ddx = (e1 * j22 - e2 * j12) / det
        ddp = (j11 * e2 - j21 * e1) / det
        xc -= ddx
        xpc -= ddp
        if abs(ddx) < 1e-15 and abs(ddp) < 1e-15:
            break
    guess[0] = xc
    guess[1] = xpc
    f1, s1, _, _ = poly_eval(c, pf, nf, xc)
    f2, _, _, _ = poly_eval(c, pt, nt, xpc)
    w = math.sqrt(1.0 + s1 * s1)
    nx = -s1 / w
    ny = 1.0 / w
    gap = nx * (x0 + ca * xpc - sa * f2 - xc) + ny * (y0 + sa * xpc + ca * f2 - f1)
    return xc, xpc, f1, nx, ny, gap


@jit
def _compliant_rhs(t, y, S, guess, v_in, mags, Q, cs, force, length, rate, out):
    """d/dt of (x0, y0, a, vx, vy, w, W_ext): Newton's laws in the body coordinates with the
    applied forces (shared) and the contact force of the model's law (shared) at the closest
    points. ``out`` receives (N, x_c, x'_c, gap)."""
    pose = y[0:3].copy()
    vel = y[3:6].copy()
    xc, xpc, f1, nx, ny, gap = _closest_points(S, y[0], y[1], y[2], guess)
    delta = -gap
    ax = xc - y[0]
    ay = f1 - y[1]
    arm = ax * ny - ay * nx
    rate_n = -(nx * vel[0] + ny * vel[1] + vel[2] * arm)
    law = S.ct_law[0]
    if law == ContactLaw.HERTZ:
        nforce = hertz_force(S.ct_par[0, 0], S.ct_par[0, 1], delta)[0]
    else:
        beta = restitution_beta(S.ct_par[0, 2], S.ct_par[0, 3], v_in[0])
        nforce = damped_hertz_force(S.ct_par[0, 0], S.ct_par[0, 1], beta, delta, rate_n)[0]
    load_magnitudes(S, t, mags)
    applied_forces(S, pose, vel, mags, Q, cs, force, length, rate)
    dy = np.empty(7)
    dy[0] = vel[0]
    dy[1] = vel[1]
    dy[2] = vel[2]
    dy[3] = (Q[0] + nforce * nx) / S.mass[0]
    dy[4] = (Q[1] + nforce * ny) / S.mass[1]
    dy[5] = (Q[2] + nforce * arm) / S.mass[2]
    Qe = np.zeros(3)
    load_forces(S, pose, mags, Qe, cs)
    dy[6] = Qe[0] * vel[0] + Qe[1] * vel[1] + Qe[2] * vel[2]
    out[0] = nforce
    out[1] = xc
    out[2] = xpc
    out[3] = gap
    out[4] = rate_n
    return dy


def _compliant_reference(model, el, t_end, t_eval, method, rtol, atol):
    """The compliant knee as a plain ODE in the tibia's coordinates (no constraint): the closest
    points by this module's own Newton iteration, the law and the applied forces shared with the
    assembly. Every change of contact (the gap crossing zero) is an event where the integration
    restarts; at the start of an impact a restitution law's approach rate is recorded there, at
    the crossing itself."""
    from ..model.assembly import build_system
    from .result import Result, build_table

    S = build_system(el)
    nf, nl = len(el.forces), len(el.loads)
    mags, Q, cs = np.zeros(nl), np.zeros(3), np.zeros((1, 2))
    force, length, rate, out = np.zeros(nf), np.zeros(nf), np.zeros(nf), np.zeros(5)
    guess = np.array([model.start.femur_x, model.start.tibia_x], dtype=float)
    v_in = np.zeros(1)
    if t_eval is None:
        t_eval = np.arange(int(round(t_end / 1e-4)) + 1) * 1e-4
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = float(t_eval[-1])
    args = (S, guess, v_in, mags, Q, cs, force, length, rate, out)

    def gap_event(t, y, *a):
        _compliant_rhs(t, y, *args)
        return out[3]
    gap_event.terminal = True

    x0, y0, a0 = el.bodies[0].pose
    y = np.array([x0, y0, a0, 0.0, 0.0, 0.0, 0.0])
    # the start touches (gap 0): the gap's events are watched from t_quiet on, when the profiles
    # have either pressed together or parted
    t_quiet = min(1e-4, t_end)
    cuts = sorted({0.0, t_quiet, t_end, *[b for ld in el.loads for b in ld.history.breakpoints() if 0.0 < b < t_end]})
    pieces = []
    t0 = 0.0
    wall = time.perf_counter()
    nfev = 0
    quiet_until = t_quiet  # no events before: the start touches, and each crossing is left behind first
    for hi in cuts[1:]:
        while t0 < hi - 1e-15:
            watch = t0 >= quiet_until - 1e-15
            end = hi if watch else min(hi, quiet_until)
            sol = solve_ivp(_compliant_rhs, (t0, end), y, method=method, rtol=rtol, atol=atol, dense_output=True, args=args,
                            events=gap_event if watch else None)
            if sol.status < 0:
                raise KneedynError(f"the reference integration failed at t = {sol.t[-1]:.6f} s: {sol.message}")
            nfev += sol.nfev
            pieces.append((t0, sol.t[-1], sol.sol, v_in[0]))
            y = sol.y[:, -1].copy()
            t_next = float(sol.t[-1])
            if sol.status == 1:  # the gap crossed zero: a lift-off or an impact
                _compliant_rhs(t_next, y, *args)
                if out[4] > 0.0:  # approaching: an impact begins; its approach rate
                    v_in[0] = out[4]
                quiet_until = t_next + 1e-6  # integrate past the crossing before watching again
            t0 = t_next
    wall = time.perf_counter() - wall
    n = t_eval.size
    states = np.empty((n, 7))
    memory = np.zeros(n)  # a restitution law's approach rate in force at each output time
    for lo, hi, f, vin in pieces:
        sel = (t_eval >= lo) & (t_eval <= hi)
        if sel.any():
            states[sel] = f(t_eval[sel]).T
            memory[sel] = vin
    Z = np.zeros((n, 6))
    V = states[:, 3:6].copy()
    LF, LL, LR, LD = np.zeros((n, nf)), np.zeros((n, nf)), np.zeros((n, nf)), np.zeros((n, nl))
    for k in range(n):
        v_in[0] = memory[k]
        _compliant_rhs(float(t_eval[k]), states[k], *args)
        Z[k] = (states[k, 0], states[k, 1], states[k, 2], out[0], out[1], out[2])
        element_state(S, Z[k, :3].copy(), V[k].copy(), cs, force, length, rate)
        LF[k], LL[k], LR[k], LD[k] = force, length, rate, mags
    table = build_table(el, S, t_eval, Z, V, LF, LL, LR, np.zeros(n, dtype=np.int64), LD, states[:, 6])
    meta = {
        "solver": {"method": f"body-coordinates-ode+{method}, contact changes as events", "rtol": rtol, "atol": atol,
                   "nfev": int(nfev), "pieces": len(pieces)},
        "model": model.to_dict(),
        "status": "END_TIME",
        "message": f"reference integration to t = {t_end:.4f} s",
    }
    return Result(table=table, metadata=meta, wall_time=wall)
