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
from ..errors import KneedynError
from ..model.knee import KneeModel, contact_pose, femoral_normal, tibia_loads
from ..model.loads import Load, ZeroLoad, load_value
from ..model.profiles import poly_derivs


@jit
def _rhs_core(cf, ct, inertia, law, par, tib, fem, l0, fload, mload, t, y, out_acc, force, length):
    """State derivative of (xc, xpc, xc', xpc', W) and the pose acceleration into out_acc."""
    xc, xpc, vxc, vxpc = y[0], y[1], y[2], y[3]
    f1, s1, k1, j1 = poly_derivs(cf, xc)
    f2, s2, k2, j2 = poly_derivs(ct, xpc)
    w1 = 1.0 + s1 * s1
    w2 = 1.0 + s2 * s2
    th1 = k1 / w1
    th2 = k2 / w2
    th1p = j1 / w1 - 2.0 * s1 * k1 * k1 / (w1 * w1)
    th2p = j2 / w2 - 2.0 * s2 * k2 * k2 / (w2 * w2)
    x0, y0, a = contact_pose(cf, ct, xc, xpc)  # the model's pose for these contact points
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
    fkind, fpar, ftt, ftv = fload
    mkind, mpar, mtt, mtv = mload
    fe = load_value(fkind, fpar, ftt, ftv, t)
    me = load_value(mkind, mpar, mtt, mtv, t)
    q = np.zeros(3)
    dq = np.zeros((3, 5))
    tibia_loads(cf, law, par, tib, fem, l0, x0, y0, a, 0.0, xc, fe, me, q, dq, force, length)
    m0, m1, m2 = inertia[0], inertia[1], inertia[2]
    # J^T M J q'' = J^T (Q - M c)
    r0 = q[0] - m0 * c_x
    r1 = q[1] - m1 * c_y
    r2 = q[2] - m2 * c_a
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
    # external power: generalized external load . pose velocity
    vx0 = j00 * vxc + j01 * vxpc
    vy0 = j10 * vxc + j11 * vxpc
    dy[4] = -fe * ca * vx0 - fe * sa * vy0 - me * adot
    return dy, x0, y0, a, vx0, vy0, adot, q[0], q[1], fe, me


@jit
def _rhs(t, y, cf, ct, inertia, law, par, tib, fem, l0, fload, mload):
    acc = np.zeros(3)
    n = l0.shape[0]
    dy = _rhs_core(cf, ct, inertia, law, par, tib, fem, l0, fload, mload, t, y, acc, np.zeros(n), np.zeros(n))[0]
    return dy


def simulate_reference(
    model: KneeModel,
    force: Load | None = None,
    moment: Load | None = None,
    *,
    t_end: float = 0.6,
    t_eval: np.ndarray | None = None,
    method: str = "DOP853",
    rtol: float = 1e-11,
    atol: float = 1e-13,
):
    """Integrate the minimal-coordinate equations from rest; returns a :class:`Result`.

    ``t_eval`` [s] are the output times (default: every 1e-4 s); output comes from the
    integrator's dense output. The integration restarts at every load breakpoint.
    """
    from ..simulate import build_table  # table layout shared with the Newmark facade
    from .result import Result

    force = force if force is not None else ZeroLoad()
    moment = moment if moment is not None else ZeroLoad()
    arr = model.arrays()
    args = (arr.cf, arr.ct, arr.inertia, arr.law, arr.par, arr.tib, arr.fem, arr.l0,
            force.kernel_args(), moment.kernel_args())
    if t_eval is None:
        t_eval = np.arange(int(round(t_end / 1e-4)) + 1) * 1e-4
    t_eval = np.asarray(t_eval, dtype=float)
    t_end = float(t_eval[-1])
    cuts = sorted({0.0, t_end, *[b for ld in (force, moment) for b in ld.breakpoints() if 0.0 < b < t_end]})
    y = np.array([model.start.femur_x, model.start.tibia_x, 0.0, 0.0, 0.0])
    states = np.empty((t_eval.size, 5))
    wall = time.perf_counter()
    nfev = 0
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(_rhs, (lo, hi), y, method=method, rtol=rtol, atol=atol, dense_output=True, args=args)
        if sol.status < 0:
            raise KneedynError(f"the reference integration failed at t = {sol.t[-1]:.6f} s: {sol.message}")
        nfev += sol.nfev
        sel = (t_eval >= lo) & (t_eval <= hi)
        states[sel] = sol.sol(t_eval[sel]).T
        y = sol.y[:, -1]
    wall = time.perf_counter() - wall
    nlig = arr.l0.shape[0]
    n = t_eval.size
    Z = np.zeros((n, 6))
    V = np.zeros((n, 3))
    LF = np.zeros((n, nlig))
    LL = np.zeros((n, nlig))
    FE = np.zeros(n)
    ME = np.zeros(n)
    work = states[:, 4]
    acc = np.zeros(3)
    for k in range(n):
        force_k = np.zeros(nlig)
        length_k = np.zeros(nlig)
        dy, x0, y0, a, vx0, vy0, adot, qx, qy, fe, me = _rhs_core(*args[:10], float(t_eval[k]), states[k], acc, force_k, length_k)
        nx, ny, _, _ = femoral_normal(arr.cf, states[k, 0])
        # Newton's law along the contact normal: M r0'' . n = (F_lig + F_ext) . n + N
        nforce = arr.inertia[0] * (acc[0] * nx + acc[1] * ny) - (qx * nx + qy * ny)
        Z[k] = (x0, y0, a, nforce, states[k, 0], states[k, 1])
        V[k] = (vx0, vy0, adot)
        LF[k] = force_k
        LL[k] = length_k
        FE[k] = fe
        ME[k] = me
    dt = float(t_eval[1] - t_eval[0]) if n > 1 else 1.0
    table = build_table(model, arr, dt, Z, V, LF, LL, np.zeros(n, dtype=np.int64), FE, ME, work)
    table["time"] = t_eval
    meta = {
        "solver": {"method": f"minimal-coordinates-lagrange+{method}", "rtol": rtol, "atol": atol, "nfev": int(nfev)},
        "model": model.to_dict(),
        "status": "END_TIME",
        "message": f"reference integration to t = {t_end:.4f} s",
    }
    return Result(table=table, metadata=meta, wall_time=wall)
