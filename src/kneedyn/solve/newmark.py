"""The paper's method: Newmark average acceleration (eq. 21) + Newton-Raphson (eq. 22-23).

Unknowns at each time station: z = (x0, y0, alpha, N, x_c, x'_c). Equations: the three
equations of motion (eq. 19) with accelerations replaced by the Newmark operator
a = 4/dt^2 (x - x_n) - 4/dt v_n - a_n, the two compatibility equations (eq. 7) and the
collinearity equation (eq. 9). The Jacobian is analytic, assembled from the model's own
derivative functions (:mod:`kneedyn.model.knee`); the whole loop is compiled with Numba and
touches no Python object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from .._jit import jit, jit_inline

from ..model.knee import add_external_load, contact_constraints, ligament_state, tibia_loads
from ..model.loads import load_limits, load_value, next_jump
from .status import Status

_END = int(Status.END_TIME)
_FLEX = int(Status.FLEXION_LIMIT)
_TURN = int(Status.TURNING_POINT)
_NEWTON = int(Status.NEWTON_FAILED)
_FDOM = int(Status.FEMUR_DOMAIN)
_TDOM = int(Status.TIBIA_DOMAIN)
_TENSION = int(Status.CONTACT_TENSION)
_NONFINITE = int(Status.NON_FINITE)
_SINGULAR = int(Status.SINGULAR)


@dataclass(frozen=True)
class NewtonSettings:
    """Newton-Raphson settings.

    Converged when every increment |dz_i| <= rtol |z_i| + atol_i (the paper: rtol = 1e-4, i.e.
    0.01 %). ``atol_length`` [m], ``atol_angle`` [rad], ``atol_force`` [N] are the floors for
    variables that pass through zero.
    """

    rtol: float = 1e-4
    atol_length: float = 1e-10
    atol_angle: float = 1e-10
    atol_force: float = 1e-6
    max_iter: int = 30

    def atol(self) -> np.ndarray:
        l, a, f = self.atol_length, self.atol_angle, self.atol_force
        return np.array([l, l, a, f, l, l])


@jit
def solve_dense(a, b, x):
    """Solve a x = b by Gaussian elimination with partial pivoting; a and b are overwritten.

    The Newton matrix is 6 x 6: an in-place elimination avoids LAPACK's copies and allocations
    in the hot loop. Returns False when a pivot vanishes (singular matrix).
    """
    n = b.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        if big == 0.0 or not np.isfinite(big):
            return False
        if p != k:
            for j in range(k, n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            f = a[i, k] * inv
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * x[j]
        x[i] = acc / a[i, i]
    return True


@jit
def newmark_system(m, z, xn, vn, an, c0, c1, fext, mext, res, jac, q, dq, cr, cj, force, length):
    """Residual ``res`` (6) and Jacobian ``jac`` (6 x 6) of the discrete equations at z."""
    cf, ct, inertia, law, par, tib, fem, l0 = m
    x0, y0, a, nf, xc, xpc = z[0], z[1], z[2], z[3], z[4], z[5]
    tibia_loads(cf, law, par, tib, fem, l0, x0, y0, a, nf, xc, fext, mext, q, dq, force, length)
    contact_constraints(cf, ct, x0, y0, a, xc, xpc, cr, cj)
    for i in range(6):
        for j in range(6):
            jac[i, j] = 0.0
    for i in range(3):
        acc = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
        res[i] = inertia[i] * acc - q[i]
        jac[i, i] = inertia[i] * c0
        for j in range(5):  # dq columns (x0, y0, alpha, N, xc) -> z columns 0..4
            jac[i, j] -= dq[i, j]
        res[3 + i] = cr[i]
        jac[3 + i, 0] = cj[i, 0]
        jac[3 + i, 1] = cj[i, 1]
        jac[3 + i, 2] = cj[i, 2]
        jac[3 + i, 4] = cj[i, 3]
        jac[3 + i, 5] = cj[i, 4]


@jit
def initial_state(m, z, fext, mext, acc, force, length):
    """Contact force N and accelerations consistent with the equations of motion at rest.

    With zero velocities the twice-differentiated contact conditions read C_z z'' = 0; together
    with the three equations of motion they fix (x0'', y0'', alpha'', N, x_c'', x'_c'').
    Returns N; writes the accelerations into ``acc``.
    """
    cf, ct, inertia, law, par, tib, fem, l0 = m
    q = np.zeros(3)
    dq = np.zeros((3, 5))
    cr = np.zeros(3)
    cj = np.zeros((3, 5))
    tibia_loads(cf, law, par, tib, fem, l0, z[0], z[1], z[2], 0.0, z[4], fext, mext, q, dq, force, length)
    contact_constraints(cf, ct, z[0], z[1], z[2], z[4], z[5], cr, cj)
    mat = np.zeros((6, 6))
    rhs = np.zeros(6)
    for i in range(3):
        mat[i, i] = inertia[i]
        mat[i, 3] = -dq[i, 3]
        rhs[i] = q[i]
        mat[3 + i, 0] = cj[i, 0]
        mat[3 + i, 1] = cj[i, 1]
        mat[3 + i, 2] = cj[i, 2]
        mat[3 + i, 4] = cj[i, 3]
        mat[3 + i, 5] = cj[i, 4]
    sol = np.zeros(6)
    if not solve_dense(mat, rhs, sol):  # the first Newton step then reports the failure
        sol[:] = np.nan
    for i in range(3):
        acc[i] = sol[i]
    return sol[3]


@jit_inline
def newton_solve(m, z, xn, vn, an, h, fe, me, rtol, atol, max_iter, res, jac, dz, q, dq, cr, cj, force, length):
    """Newton-Raphson on the step of length ``h`` [s] from (xn, vn, an); z holds the predictor
    and receives the solution. Returns (code, iterations, info): code 0 when converged, else a
    failure status (info: the largest residual for Newton, inf for non-finite values)."""
    c0 = 4.0 / (h * h)
    c1 = 4.0 / h
    it = 0
    while it < max_iter:
        it += 1
        newmark_system(m, z, xn, vn, an, c0, c1, fe, me, res, jac, q, dq, cr, cj, force, length)
        for i in range(6):
            res[i] = -res[i]
        if not solve_dense(jac, res, dz):
            return _SINGULAR, it, 0.0
        done = True
        for i in range(6):
            if not np.isfinite(dz[i]):
                return _NONFINITE, it, np.inf
            if abs(dz[i]) > rtol * abs(z[i]) + atol[i]:
                done = False
            z[i] += dz[i]
        if done:
            return 0, it, 0.0
    rnorm = 0.0
    for i in range(6):
        rnorm = max(rnorm, abs(res[i]))
    return _NEWTON, it, rnorm


@jit_inline
def _advance(z, xn, vn, an, h):
    """Newmark update of the kinematic variables after a step of ``h``: (xn, vn, an) <- new."""
    c0 = 4.0 / (h * h)
    c1 = 4.0 / h
    for i in range(3):
        a_new = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
        vn[i] = vn[i] + 0.5 * h * (an[i] + a_new)
        an[i] = a_new
        xn[i] = z[i]


@jit_inline
def _next_jump(fkind, fpar, mkind, mpar, t0, eps):
    """The first load jump after ``t0`` [s] (force or moment), or inf."""
    tf = next_jump(fkind, fpar, t0, np.inf, eps)
    tm = next_jump(mkind, mpar, t0, np.inf, eps)
    if tf < 0.0:
        tf = np.inf
    if tm < 0.0:
        tm = np.inf
    return min(tf, tm)


@jit_inline
def _step_work(qs, qe, dqj, f_end, m_end, x_start, z):
    """External work over a (sub-)step, trapezoidal in the load; qs <- the load at its end."""
    for i in range(3):
        qe[i] = 0.0
    add_external_load(f_end, m_end, z[2], qe, dqj)
    w = 0.0
    for i in range(3):
        w += 0.5 * (qs[i] + qe[i]) * (z[i] - x_start[i])
        qs[i] = qe[i]
    return w


@jit
def _substeps(m, z, xn, vn, an, row, f0, m0, fload, mload, jump, t_cur, t, eps, rtol, atol, max_iter,
              res, jac, dz, q, dq, cr, cj, force, length, qs, qe, qj, dqj):
    """The sub-steps of a step (t_cur, t) that holds load jumps, out of the hot loop's way.

    Each ends on a jump with the load's left limit; then the accelerations take the jump of the
    external load (M da = dQ_ext), so that the trapezoidal impulse on both sides is exact.
    Returns (code, info, t_cur, iterations, next jump, external work of the sub-steps).
    """
    fkind, fpar, ftt, ftv = fload
    mkind, mpar, mtt, mtv = mload
    for i in range(3):
        qs[i] = 0.0
    add_external_load(f0, m0, xn[2], qs, dqj)
    for i in range(3, 6):
        z[i] = row[i]
    its = 0
    work = 0.0
    while jump < t - eps:
        h = jump - t_cur
        for i in range(3):
            z[i] = xn[i] + h * vn[i] + 0.5 * h * h * an[i]
        f_left, f_right = load_limits(fkind, fpar, ftt, ftv, jump)
        m_left, m_right = load_limits(mkind, mpar, mtt, mtv, jump)
        code, it, info = newton_solve(m, z, xn, vn, an, h, f_left, m_left, rtol, atol, max_iter,
                                      res, jac, dz, q, dq, cr, cj, force, length)
        its += it
        if code != 0:
            return code, info, t_cur, its, jump, work
        work += _step_work(qs, qe, dqj, f_left, m_left, xn, z)
        _advance(z, xn, vn, an, h)
        for i in range(3):
            qj[i] = 0.0
        add_external_load(f_right - f_left, m_right - m_left, z[2], qj, dqj)
        for i in range(3):
            an[i] += qj[i] / m[2][i]
            qs[i] += qj[i]
        t_cur = jump
        jump = _next_jump(fkind, fpar, mkind, mpar, jump, eps)
    return 0, 0.0, t_cur, its, jump, work


@jit
def newmark_run(m, dom_f, dom_t, fload, mload, z0, dt, nsteps, alpha_stop, stop_turning,
                turn_tol, unilateral, rtol, atol, max_iter, Z, V, A, LF, LL, IT, FE, ME, WE):
    """Integrate from the pose z0 at rest for ``nsteps`` steps of ``dt`` [s].

    Outputs are written row by row into Z (n+1, 6), V, A (n+1, 3), LF, LL (n+1, n_lig), IT,
    FE, ME (n+1). Returns ``(status, last_row, step_of_failure, info, turning_row)``.

    The turning point is the end of the extension phase: the row of least alpha, confirmed once
    alpha has risen ``turn_tol`` [rad] above it (after the knee has extended by ``turn_tol``).
    The hysteresis keeps the fast anterior-posterior rocking that rides on the extension from
    being taken for the reversal. ``turning_row`` is -1 when none was confirmed.
    """
    fkind, fpar, ftt, ftv = fload
    mkind, mpar, mtt, mtv = mload
    nlig = LF.shape[1]
    force = np.zeros(nlig)
    length = np.zeros(nlig)
    res = np.zeros(6)
    jac = np.zeros((6, 6))
    dz = np.zeros(6)
    q = np.zeros(3)
    dq = np.zeros((3, 5))
    cr = np.zeros(3)
    cj = np.zeros((3, 5))
    z = z0.copy()
    fe = load_value(fkind, fpar, ftt, ftv, 0.0)
    me = load_value(mkind, mpar, mtt, mtv, 0.0)
    acc = np.zeros(3)
    z[3] = initial_state(m, z, fe, me, acc, force, length)
    for i in range(6):
        Z[0, i] = z[i]
    for i in range(3):
        V[0, i] = 0.0
        A[0, i] = acc[i]
    for k in range(nlig):
        LF[0, k] = force[k]
        LL[0, k] = length[k]
    IT[0] = 0
    FE[0] = fe
    ME[0] = me
    c0_dt = 4.0 / (dt * dt)
    c1_dt = 4.0 / dt
    xn = np.zeros(3)
    vn = np.zeros(3)
    an = np.zeros(3)
    alpha_min = z[2]
    row_min = 0
    turn_row = -1
    eps = 1e-9 * dt
    qs = np.zeros(3)
    qe = np.zeros(3)
    qj = np.zeros(3)
    dqj = np.zeros((3, 5))
    WE[0] = np.nan
    jump = _next_jump(fkind, fpar, mkind, mpar, 0.0, eps)
    for n in range(nsteps):
        t = (n + 1) * dt
        fe = load_value(fkind, fpar, ftt, ftv, t)
        me = load_value(mkind, mpar, mtt, mtv, t)
        for i in range(3):
            xn[i] = Z[n, i]
            vn[i] = V[n, i]
            an[i] = A[n, i]
        # A load jump inside the step (a pulse whose ends are not on the time grid) is stepped
        # onto exactly (:func:`_substeps`), which keeps the scheme second order. A jump on a
        # grid point needs none of this: there the load takes the mean of its limits.
        h = dt
        c0 = c0_dt
        c1 = c1_dt
        its = 0
        substep = False
        work = 0.0
        if jump < t - eps:
            code, info, t_cur, its, jump, work = _substeps(
                m, z, xn, vn, an, Z[n], FE[n], ME[n], fload, mload, jump, n * dt, t, eps, rtol, atol, max_iter,
                res, jac, dz, q, dq, cr, cj, force, length, qs, qe, qj, dqj)
            if code != 0:
                return code, n, n + 1, info, turn_row
            substep = True
            h = t - t_cur
            c0 = 4.0 / (h * h)
            c1 = 4.0 / h
        if jump <= t + eps:  # on this grid point: handled by the mean of the limits
            jump = _next_jump(fkind, fpar, mkind, mpar, t, eps)
        for i in range(3):
            z[i] = xn[i] + h * vn[i] + 0.5 * h * h * an[i]
        # algebraic unknowns: quadratic extrapolation (the contact points rock fast); N from
        # every other station, because the trapezoidal rule leaves a period-2-dt ripple on the
        # multiplier that extrapolating neighbours would amplify. A good predictor saves the
        # second Newton iteration in most steps.
        # After sub-steps, their solution is the predictor.
        if not substep:
            for i in range(4, 6):
                if n >= 2:
                    z[i] = 3.0 * Z[n, i] - 3.0 * Z[n - 1, i] + Z[n - 2, i]
                else:
                    z[i] = Z[n, i]
            if n >= 5:
                z[3] = 3.0 * Z[n - 1, 3] - 3.0 * Z[n - 3, 3] + Z[n - 5, 3]
            else:
                z[3] = Z[n, 3]
        # The iteration of newton_solve, written out here: called as a function (even inlined by
        # Numba) it made the 5,000-step paper case take 12-13 ms instead of 10 ms.
        converged = False
        it = 0
        rnorm = 0.0
        while it < max_iter:
            it += 1
            newmark_system(m, z, xn, vn, an, c0, c1, fe, me, res, jac, q, dq, cr, cj, force, length)
            for i in range(6):
                res[i] = -res[i]
            if not solve_dense(jac, res, dz):
                return _SINGULAR, n, n + 1, 0.0, turn_row
            done = True
            for i in range(6):
                if not np.isfinite(dz[i]):
                    return _NONFINITE, n, n + 1, np.inf, turn_row
                if abs(dz[i]) > rtol * abs(z[i]) + atol[i]:
                    done = False
                z[i] += dz[i]
            if done:
                converged = True
                break
        if not converged:
            rnorm = 0.0
            for i in range(6):
                rnorm = max(rnorm, abs(res[i]))
            return _NEWTON, n, n + 1, rnorm, turn_row
        if z[4] < dom_f[0] or z[4] > dom_f[1]:
            return _FDOM, n, n + 1, 0.0, turn_row
        if z[5] < dom_t[0] or z[5] > dom_t[1]:
            return _TDOM, n, n + 1, 0.0, turn_row
        if unilateral and z[3] < 0.0:
            return _TENSION, n, n + 1, z[3], turn_row
        # ligament state at the converged point
        ligament_state(m[3], m[4], m[5], m[6], m[7], z[0], z[1], z[2], force, length)
        for i in range(6):
            Z[n + 1, i] = z[i]
        if substep:
            work += _step_work(qs, qe, dqj, fe, me, xn, z)
            WE[n + 1] = work
        else:
            WE[n + 1] = np.nan
        for i in range(3):
            a_new = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
            A[n + 1, i] = a_new
            V[n + 1, i] = vn[i] + 0.5 * h * (an[i] + a_new)
        for k in range(nlig):
            LF[n + 1, k] = force[k]
            LL[n + 1, k] = length[k]
        IT[n + 1] = its + it
        FE[n + 1] = fe
        ME[n + 1] = me
        if turn_row < 0:
            if z[2] < alpha_min:
                alpha_min = z[2]
                row_min = n + 1
            elif z[2] - alpha_min > turn_tol and Z[0, 2] - alpha_min > turn_tol:
                turn_row = row_min
                if stop_turning:
                    return _TURN, turn_row, -1, 0.0, turn_row
        if z[2] <= alpha_stop:
            return _FLEX, n + 1, -1, 0.0, turn_row
    return _END, nsteps, -1, 0.0, turn_row
