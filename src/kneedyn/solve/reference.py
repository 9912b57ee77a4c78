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
from ..model.assembly import (applied_forces, element_state, load_forces, load_magnitudes, pose_in_frame,
                              vector_in_frame)
from ..model.contact import (PAR_CHI, PAR_DISSIPATION, PAR_EXPONENT, PAR_RESTITUTION, PAR_STIFFNESS, SETTLE_SPEED,
                             ContactLaw, is_elastic, contact_pose, damped_force, elastic_force, femoral_normal,
                             impact_impulse)
from ..model.knee import KneeModel
from ..model.loads import Load, ZeroLoad, paper_force, paper_moment
from ..model.profiles import poly_eval
from .newmark import IMPACT_CONTACT, IMPACT_REBOUND, LIFT_OFF


@jit
def _minimal_kinematics(c, pf, nf, pt, nt, xc, xpc, vxc, vxpc, J, cv, pose, vel):
    """A body in rigid contact, in its femoral profile's frame: the pose (x0, y0, alpha) the
    contact abscissae (xc, xpc) give it, its Jacobian J = d pose / d(xc, xpc) (3 x 2), the
    convective part ``cv`` of its acceleration (the pose acceleration at zero q'') and its
    velocity, all written into the arrays given. Returns the femoral profile's value f1(xc)."""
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
    rhx = xc - x0  # rho = T r'c, the body's contact point relative to its centre of mass
    rhy = f1 - y0
    tax = ca - sa * s2  # tau = T (1, f2'), the body's tangent in the frame
    tay = sa + ca * s2
    J[0, 0] = 1.0 + rhy * th1
    J[1, 0] = s1 - rhx * th1
    J[2, 0] = th1
    J[0, 1] = -rhy * th2 - tax
    J[1, 1] = rhx * th2 - tay
    J[2, 1] = -th2
    adot = J[2, 0] * vxc + J[2, 1] * vxpc
    c_a = th1p * vxc * vxc - th2p * vxpc * vxpc
    # T'' rho = -rho ; T' v = R90 T v ; T (0, k2) = k2 (-sa, ca)
    bx = -rhx * adot * adot + (-rhy) * c_a + 2.0 * (-tay) * adot * vxpc + (-sa * k2) * vxpc * vxpc
    by = -rhy * adot * adot + rhx * c_a + 2.0 * tax * adot * vxpc + (ca * k2) * vxpc * vxpc
    cv[0] = 0.0 - bx
    cv[1] = k1 * vxc * vxc - by
    cv[2] = c_a
    pose[0] = x0
    pose[1] = y0
    pose[2] = a
    vel[0] = J[0, 0] * vxc + J[0, 1] * vxpc
    vel[1] = J[1, 0] * vxc + J[1, 1] * vxpc
    vel[2] = adot
    return f1


@jit
def _closest_points(c, pf, nf, pt, nt, x0, y0, a, guess):
    """The closest points (x_c, x'_c) of a pair's profiles at the pose (x0, y0, a) of the body in
    the femoral profile's frame, by Newton's method from ``guess`` (overwritten): the separation
    along the femoral tangent vanishes and the tangents are parallel. Written here from the
    geometry, not from the assembly's rows. Returns (xc, xpc, f1, nx, ny, gap)."""
    ca = math.cos(a)
    sa = math.sin(a)
    xc = guess[0]
    xpc = guess[1]
    for _ in range(50):
        f1, s1, k1, _ = poly_eval(c, pf, nf, xc)
        f2, s2, k2, _ = poly_eval(c, pt, nt, xpc)
        dx = x0 + ca * xpc - sa * f2 - xc
        dy = y0 + sa * xpc + ca * f2 - f1
        tx = ca - sa * s2  # the body's tangent T(a) (1, f2') in the frame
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
def reference_rhs(t, y, S, pair, minimal, off, guess, v_in, mags, Q, cs, force, length, rate, out):
    """d/dt of the reference's state and, in ``out`` (n_contact, 5), each pair's (N, x_c, x'_c,
    gap, penetration rate).

    Body b carries one pair, ``pair[b]``. Its position states start at ``off[b]``, its
    velocity states n_pos later; the external work is the last state. A body in **rigid**
    contact (``minimal[b]`` = 1: the rigid law, or a rigid-unilateral pair in contact) has the contact abscissae (xc, xpc) as its coordinates (the minimal coordinates,
    in which the frictionless contact does no work), Lagrange's equations
    J^T M (J q'' + c) = J^T Q; its contact force follows from Newton's law along the normal,
    N = M a . n - Q . n. A body in **compliant** contact has its pose (x, y, theta) and Newton's
    equations M q'' = Q + N (n, a x n) with the law's N at the closest points (none for a
    rigid-unilateral pair apart). Q: the applied
    forces of the model's own elements (shared); a pair whose femoral profile has a frame of its
    own works in that frame and its results are rotated back.
    """
    c = S.prof_c
    fr = S.prof_frame
    nb = pair.shape[0]
    npos = y.shape[0] // 2
    pose = np.empty(3 * nb)
    vel = np.empty(3 * nb)
    J = np.zeros((nb, 3, 2))
    cv = np.zeros((nb, 3))
    pl = np.empty(3)
    vl = np.empty(3)
    Jl = np.empty((3, 2))
    cl = np.empty(3)
    nrm = np.zeros((nb, 2))  # each body's contact normal (femur frame)
    arm = np.zeros(nb)
    for b in range(nb):
        k = pair[b]
        pf = S.ct_prof[k, 0]
        pt = S.ct_prof[k, 1]
        nf = S.prof_n[pf]
        nt = S.prof_n[pt]
        o = off[b]
        co = fr[pf, 3]
        si = fr[pf, 4]
        if minimal[b]:
            xc = y[o]
            xpc = y[o + 1]
            f1 = _minimal_kinematics(c, pf, nf, pt, nt, xc, xpc, y[npos + o], y[npos + o + 1], Jl, cl, pl, vl)
            pose[3 * b] = fr[pf, 0] + co * pl[0] - si * pl[1]
            pose[3 * b + 1] = fr[pf, 1] + si * pl[0] + co * pl[1]
            pose[3 * b + 2] = pl[2] + fr[pf, 2]
            vel[3 * b] = co * vl[0] - si * vl[1]
            vel[3 * b + 1] = si * vl[0] + co * vl[1]
            vel[3 * b + 2] = vl[2]
            for j in range(2):
                J[b, 0, j] = co * Jl[0, j] - si * Jl[1, j]
                J[b, 1, j] = si * Jl[0, j] + co * Jl[1, j]
                J[b, 2, j] = Jl[2, j]
            cv[b, 0] = co * cl[0] - si * cl[1]
            cv[b, 1] = si * cl[0] + co * cl[1]
            cv[b, 2] = cl[2]
            nx, ny, _, _ = femoral_normal(c, pf, nf, xc)
            out[k, 1] = xc
            out[k, 2] = xpc
            out[k, 3] = 0.0
            out[k, 4] = 0.0
        else:
            for i in range(3):
                pose[3 * b + i] = y[o + i]
                vel[3 * b + i] = y[npos + o + i]
            x0, y0, a = pose_in_frame(fr, pf, y[o], y[o + 1], y[o + 2])
            vx, vy = vector_in_frame(fr, pf, vel[3 * b], vel[3 * b + 1])
            xc, xpc, f1, nx, ny, gap = _closest_points(c, pf, nf, pt, nt, x0, y0, a, guess[k])
            arm[b] = (xc - x0) * ny - (f1 - y0) * nx
            rate_n = -(nx * vx + ny * vy + vel[3 * b + 2] * arm[b])
            delta = -gap
            if S.ct_law[k] == ContactLaw.RIGID_UNILATERAL:  # apart
                nforce = 0.0
            elif is_elastic(S.ct_law[k]):  # undamped (a foundation's c0, h, R in the same slots)
                nforce = elastic_force(S.ct_law[k], S.ct_par[k, PAR_STIFFNESS], S.ct_par[k, PAR_EXPONENT],
                                       S.ct_par[k, PAR_DISSIPATION], delta)[0]
            else:  # damped (the law's own function, as the assembly's)
                nforce = damped_force(S.ct_law[k], S.ct_par[k, PAR_STIFFNESS], S.ct_par[k, PAR_EXPONENT],
                                      S.ct_par[k, PAR_DISSIPATION], S.ct_par[k, PAR_CHI], v_in[k], delta, rate_n)[0]
            out[k, 0] = nforce
            out[k, 1] = xc
            out[k, 2] = xpc
            out[k, 3] = gap
            out[k, 4] = rate_n
        nrm[b, 0] = co * nx - si * ny
        nrm[b, 1] = si * nx + co * ny
    load_magnitudes(S, t, mags)
    applied_forces(S, pose, vel, mags, Q, cs, force, length, rate)
    dy = np.empty(y.shape[0])
    acc = np.empty(3)
    for b in range(nb):
        k = pair[b]
        o = off[b]
        i = 3 * b
        m0, m1, m2 = S.mass[i], S.mass[i + 1], S.mass[i + 2]
        if minimal[b]:
            # J^T M J q'' = J^T (Q - M c)
            r0 = Q[i] - m0 * cv[b, 0]
            r1 = Q[i + 1] - m1 * cv[b, 1]
            r2 = Q[i + 2] - m2 * cv[b, 2]
            a11 = m0 * J[b, 0, 0] ** 2 + m1 * J[b, 1, 0] ** 2 + m2 * J[b, 2, 0] ** 2
            a12 = m0 * J[b, 0, 0] * J[b, 0, 1] + m1 * J[b, 1, 0] * J[b, 1, 1] + m2 * J[b, 2, 0] * J[b, 2, 1]
            a22 = m0 * J[b, 0, 1] ** 2 + m1 * J[b, 1, 1] ** 2 + m2 * J[b, 2, 1] ** 2
            b1 = J[b, 0, 0] * r0 + J[b, 1, 0] * r1 + J[b, 2, 0] * r2
            b2 = J[b, 0, 1] * r0 + J[b, 1, 1] * r1 + J[b, 2, 1] * r2
            det = a11 * a22 - a12 * a12
            qa = (a22 * b1 - a12 * b2) / det
            qb = (a11 * b2 - a12 * b1) / det
            for r in range(3):
                acc[r] = J[b, r, 0] * qa + J[b, r, 1] * qb + cv[b, r]
            # Newton's law along the contact normal: M a . n = Q . n + N
            out[k, 0] = m0 * (acc[0] * nrm[b, 0] + acc[1] * nrm[b, 1]) - (Q[i] * nrm[b, 0] + Q[i + 1] * nrm[b, 1])
            dy[o] = y[npos + o]
            dy[o + 1] = y[npos + o + 1]
            dy[npos + o] = qa
            dy[npos + o + 1] = qb
        else:
            nforce = out[k, 0]
            for r in range(3):
                dy[o + r] = vel[i + r]
            dy[npos + o] = (Q[i] + nforce * nrm[b, 0]) / m0
            dy[npos + o + 1] = (Q[i + 1] + nforce * nrm[b, 1]) / m1
            dy[npos + o + 2] = (Q[i + 2] + nforce * arm[b]) / m2
    # external power: the body loads' generalized force (no elements, no gravity) . velocity
    Qe = np.zeros(3 * nb)
    load_forces(S, pose, mags, Qe, cs)
    power = 0.0
    for i in range(3 * nb):
        power += Qe[i] * vel[i]
    dy[y.shape[0] - 1] = power
    # the poses and velocities, for the caller (appended after the derivative)
    full = np.empty(y.shape[0] + 6 * nb)
    full[: y.shape[0]] = dy
    full[y.shape[0]: y.shape[0] + 3 * nb] = pose
    full[y.shape[0] + 3 * nb:] = vel
    return full


def _unilateral_switch(S, b, k, t, y, state, rhs, layout, log):
    """A rigid-unilateral body's change of coordinates at its event at t: a lift-off (N = 0)
    trades the contact abscissae for the pose; an impact (gap 0) applies Newton's impact law along
    the normal found by the reference's own closest-point search and, if the bodies stay
    together, trades the pose for the abscissae and their rates. A contact that would have to
    pull at once parts again. Returns the new state (``state["args"]`` gets its layout)."""
    pair, minimal, off, guess = state["args"][1:5]
    out = state["args"][-1]
    full = rhs(t, y)
    nb = pair.shape[0]
    pose = full[y.shape[0]: y.shape[0] + 3 * nb].copy()
    vel = full[y.shape[0] + 3 * nb:].copy()
    new = minimal.copy()
    if minimal[b]:
        new[b] = 0
        log.append((t, LIFT_OFF, k, 0.0, out[k, 4], 0.0, 0.0))
        return _pack(S, new, y, pose, vel, state, layout)
    pf, pt = S.ct_prof[k]
    fr = S.prof_frame
    x0, y0, a = pose_in_frame(fr, pf, *pose[3 * b: 3 * b + 3])
    xc, xpc, f1, nx, ny, gap = _closest_points(S.prof_c, pf, S.prof_n[pf], pt, S.prof_n[pt], x0, y0, a, guess[k])
    arm = (xc - x0) * ny - (f1 - y0) * nx
    gx, gy = fr[pf, 3] * nx - fr[pf, 4] * ny, fr[pf, 4] * nx + fr[pf, 3] * ny  # the normal in the femur frame
    m, inertia = S.mass[3 * b], S.mass[3 * b + 2]
    approach = max(-(gx * vel[3 * b] + gy * vel[3 * b + 1] + arm * vel[3 * b + 2]), 0.0)
    e = S.ct_par[k, PAR_RESTITUTION]
    close = e * approach < SETTLE_SPEED
    p, loss = impact_impulse(0.0 if close else e, approach, 1.0 / m + arm * arm / inertia)
    vel[3 * b: 3 * b + 3] += p * np.array([gx / m, gy / m, arm / inertia])
    log.append((t, IMPACT_CONTACT if close else IMPACT_REBOUND, k, gap, approach, p, loss))
    if not close:
        return _pack(S, new, y, pose, vel, state, layout)
    new[b] = 1
    y_new = _pack(S, new, y, pose, vel, state, layout)
    rhs(t, y_new)
    if out[k, 0] >= 0.0:
        return y_new
    log.append((t, LIFT_OFF, k, 0.0, 0.0, 0.0, 0.0))  # the contact would pull: the bodies part at once
    new[b] = 0
    state["args"] = (state["args"][0], pair, minimal, off, *state["args"][4:])
    return _pack(S, new, y, pose, vel, state, layout)


def _pack(S, new, y, pose, vel, state, layout):
    """The state for the coordinates ``new`` (1: minimal, per body) from the state ``y`` in the
    current ones, the poses and the velocities (after any impulse)."""
    args = state["args"]
    pair, minimal, off, guess = args[1:5]
    npos = y.shape[0] // 2
    new_off, new_npos = layout(new)
    y_new = np.zeros(2 * new_npos + 1)
    y_new[-1] = y[-1]  # the external work
    for j in range(pair.shape[0]):
        o, no = off[j], new_off[j]
        if new[j] and minimal[j]:
            y_new[no: no + 2] = y[o: o + 2]
            y_new[new_npos + no: new_npos + no + 2] = y[npos + o: npos + o + 2]
        elif new[j]:  # to the contact abscissae and their rates, by least squares on the pose's Jacobian
            pf, pt = S.ct_prof[pair[j]]
            vl = np.array([*vector_in_frame(S.prof_frame, pf, vel[3 * j], vel[3 * j + 1]), vel[3 * j + 2]])
            J, cv, pl, vv = np.zeros((3, 2)), np.zeros(3), np.zeros(3), np.zeros(3)
            xc, xpc = guess[pair[j]]
            _minimal_kinematics(S.prof_c, pf, S.prof_n[pf], pt, S.prof_n[pt], xc, xpc, 0.0, 0.0, J, cv, pl, vv)
            y_new[no: no + 2] = (xc, xpc)
            y_new[new_npos + no: new_npos + no + 2] = np.linalg.lstsq(J, vl, rcond=None)[0]
        else:
            y_new[no: no + 3] = pose[3 * j: 3 * j + 3]
            y_new[new_npos + no: new_npos + no + 3] = vel[3 * j: 3 * j + 3]
    state["args"] = (args[0], pair, new.copy(), new_off, *args[4:])
    return y_new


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
    """Integrate the reference equations (:func:`reference_rhs`) from rest; returns a :class:`Result`.

    ``t_eval`` [s] are the output times (default: every 1e-4 s); output comes from the
    integrator's dense output. The integration restarts at every load breakpoint, and at every
    change of a compliant pair's contact (its gap crossing zero: a lift-off or an impact, an
    event located by the integrator), where a restitution law records its approach rate, and at
    every lift-off (N = 0) and impact (gap = 0) of a rigid-unilateral pair, where its body
    changes coordinates (:func:`_unilateral_switch`; the events are in the metadata).
    ``loads``: further body loads, as for :func:`kneedyn.simulate`.
    """
    from ..model.assembly import build_system
    from .result import Result, build_table, event_records

    force = force if force is not None else ZeroLoad()
    moment = moment if moment is not None else ZeroLoad()
    el = model.elements((paper_force(force), paper_moment(moment), *tuple(loads)))
    nb = len(el.bodies)
    carried = [[k for k, c in enumerate(el.contacts) if el.profiles[c.profiles[1]].body == b] for b in range(nb)]
    if any(len(p) != 1 for p in carried) or len(el.contacts) != nb:
        raise InputError("model", "the reference covers bodies that each touch the femur through one contact pair.")
    S = build_system(el)
    pair = np.array([p[0] for p in carried], dtype=np.int64)
    laws = [el.contacts[k].law for k in pair]
    minimal = np.array([law in (ContactLaw.RIGID, ContactLaw.RIGID_UNILATERAL) for law in laws], dtype=np.int64)
    nf, nl, nc = len(el.forces), len(el.loads), len(el.contacts)
    guess = np.array([c.start for c in el.contacts], dtype=float).reshape(nc, 2)
    v_in = np.zeros(nc)
    out = np.zeros((nc, 5))
    mags, Q, cs = np.zeros(nl), np.zeros(3 * nb), np.zeros((nb, 2))
    force_k, length_k, rate_k = np.zeros(nf), np.zeros(nf), np.zeros(nf)

    def layout(minimal):
        off = np.cumsum([0] + [2 if r else 3 for r in minimal])[:-1].astype(np.int64)
        return off, int(sum(2 if r else 3 for r in minimal))

    off, npos = layout(minimal)
    y = np.zeros(2 * npos + 1)
    for b, k in enumerate(pair):
        y[off[b]: off[b] + (2 if minimal[b] else 3)] = el.contacts[k].start if minimal[b] else el.bodies[b].pose
    compliant = [k for b, k in enumerate(pair) if laws[b].compliant]
    unilateral = [b for b in range(nb) if laws[b] == ContactLaw.RIGID_UNILATERAL]
    state = {"args": (S, pair, minimal.copy(), off, guess, v_in, mags, Q, cs, force_k, length_k, rate_k, out)}

    def rhs(t, yy):
        return reference_rhs(t, yy, *state["args"])

    def gap_event(k):
        def event(t, yy):
            rhs(t, yy)
            return out[k, 3]
        event.terminal = True
        return event

    def unilateral_event(b):  # in contact: N falls through 0; apart: the gap closes
        def event(t, yy):
            rhs(t, yy)
            return out[pair[b], 0] if state["args"][2][b] else out[pair[b], 3]
        event.terminal = True
        event.direction = -1.0
        return event
    events = [gap_event(k) for k in compliant] + [unilateral_event(b) for b in unilateral]
    log = []  # the rigid-unilateral pairs' events: (time, kind, pair, gap, approach, impulse, dissipated)

    if t_eval is None:
        t_eval = np.arange(int(round(t_end / 1e-4)) + 1) * 1e-4
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = float(t_eval[-1])
    # a compliant start touches (gap 0): its events are watched from t_quiet on, when the
    # profiles have either pressed together or parted
    t_quiet = min(1e-4, t_end) if compliant else 0.0
    cuts = sorted({0.0, t_quiet, t_end, *[b for ld in el.loads for b in ld.history.breakpoints() if 0.0 < b < t_end]})
    pieces = []
    t0 = 0.0
    wall = time.perf_counter()
    nfev = 0
    quiet_until = t_quiet  # no events before: the start touches, and each crossing is left behind first
    for hi in cuts[1:]:
        while t0 < hi - 1e-15:
            watch = bool(events) and t0 >= quiet_until - 1e-15
            end = hi if watch or not events else min(hi, quiet_until)
            start_guess = guess.copy()  # the closest points at the piece's start: its rows' search starts there
            sol = solve_ivp(lambda t, yy: rhs(t, yy)[: yy.shape[0]], (t0, end), y, method=method, rtol=rtol, atol=atol,
                            dense_output=True, events=events if watch else None)
            if sol.status < 0:
                raise KneedynError(f"the reference integration failed at t = {sol.t[-1]:.6f} s: {sol.message}")
            nfev += sol.nfev
            pieces.append((t0, sol.t[-1], sol.sol, v_in.copy(), state["args"], start_guess))
            y = sol.y[:, -1].copy()
            t_next = float(sol.t[-1])
            if sol.status == 1:  # a gap crossed zero: a lift-off or an impact
                rhs(t_next, y)
                for i, k in enumerate(compliant):
                    if sol.t_events[i].size and out[k, 4] > 0.0:  # approaching: an impact begins; its approach rate
                        v_in[k] = out[k, 4]
                for i, b in enumerate(unilateral):
                    if sol.t_events[len(compliant) + i].size:
                        y = _unilateral_switch(S, b, pair[b], t_next, y, state, rhs, layout, log)
                quiet_until = t_next + 1e-6  # integrate past the crossing before watching again
            t0 = t_next
    wall = time.perf_counter() - wall
    n = t_eval.size
    nq = 3 * nb
    Z = np.zeros((n, nq + 3 * nc))
    V = np.zeros((n, nq))
    LF, LL, LR, LD = np.zeros((n, nf)), np.zeros((n, nf)), np.zeros((n, nf)), np.zeros((n, nl))
    W = np.zeros(n)
    for lo, hi, f, vin, args, start_guess in pieces:  # each piece with its own coordinates; a later piece wins at a shared end
        # the closest-point search follows the rows in time from the piece's start: from where the
        # integration left it (its end), it can lock onto a far branch of the profiles and follow
        # it (a compliant knee's table was wrong up to 0.1 s in rect 180 N, its integration right)
        guess[:] = start_guess
        for k in np.flatnonzero((t_eval >= lo) & (t_eval <= hi)):
            v_in[:] = vin
            yk = f(float(t_eval[k]))
            full = reference_rhs(float(t_eval[k]), yk, *args)
            Z[k, :nq] = full[yk.size: yk.size + nq]
            V[k] = full[yk.size + nq:]
            for m in range(nc):
                iz = int(S.ct_z[m])
                Z[k, iz: iz + 3] = out[m, :3]
            element_state(S, Z[k, :nq].copy(), V[k].copy(), cs, force_k, length_k, rate_k)  # with the lengthening rates
            LF[k], LL[k], LR[k], LD[k], W[k] = force_k, length_k, rate_k, mags, yk[-1]
    events_arr = np.array(log, dtype=float).reshape(len(log), 7)
    table = build_table(el, S, t_eval, Z, V, LF, LL, LR, np.zeros(n, dtype=np.int64), LD, W, events_arr)
    how = " + ".join(sorted({"minimal-coordinates-lagrange" if r else "body-coordinates-ode" for r in minimal}
                            | ({"body-coordinates-ode"} if unilateral else set())))
    meta = {
        "solver": {"method": f"{how}+{method}" + (", contact changes as events" if compliant or unilateral else ""),
                   "rtol": rtol, "atol": atol, "nfev": int(nfev), "pieces": len(pieces)},
        **({"contact_events": event_records(el, events_arr)} if unilateral else {}),
        "model": model.to_dict(),
        "elements": el.describe(),  # the force elements and derived outputs Result.summary reads, as a run's
        "status": "END_TIME",
        "message": f"reference integration to t = {t_end:.4f} s",
    }
    return Result(table=table, metadata=meta, wall_time=wall)
