"""The paper's method: Newmark average acceleration (eq. 21) + Newton-Raphson (eq. 22-23).

The stepper knows n unknowns z, the model's residual R and its tangent, and its own settings:
nothing about which bodies, ligaments or contacts exist. The model
(:func:`kneedyn.model.assembly.assemble`) gives R(z, q', q'', t) = [M q'' - Q ; constraints],
K = dR/dz and C = dR/dq'; the stepper replaces the accelerations and velocities of the body
coordinates by the Newmark operator, q'' = 4/h^2 (q - q_n) - 4/h q'_n - q''_n and
q' = q'_n + h/2 (q''_n + q''), so that its Newton matrix is J = K + 2/h C + 4/h^2 M. For the
paper's knee z = (x0, y0, alpha, N, x_c, x'_c): the equations of motion (eq. 19), the
compatibility equations (eq. 7) and the collinearity equation (eq. 9). The whole loop is
compiled with Numba and touches no Python object.

The unknowns' kinds (:class:`kneedyn.model.assembly.Unknown`) set the Newton floors and the
predictor: coordinates by the Newmark predictor, contact abscissae by quadratic extrapolation,
multipliers from every other station.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba.core.types import Tuple, float64, int64

from .._jit import clear_bind_error, jit, jit_cold, jit_inner, jit_ir, jit_lazy, raise_bind_error

from ..model.assembly import (RunState, Unknown, assemble, borrowed, borrowed_array, borrowed_state, check_contacts,
                              contact_rows, element_state, load_forces, load_magnitude_limits, load_magnitudes,
                              new_run_state, next_load_jump, pair_constrained, pair_gap_rate, pair_normal_arm,
                              update_contact_memory)
from ..model.contact import PAR_RESTITUTION, SETTLE_SPEED, ContactLaw, impact_impulse
from .status import CHATTER, DOMAIN, END, FLEX, NEWTON, NONFINITE, SINGULAR, TENSION, TURN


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

    def atol(self, kinds: np.ndarray) -> np.ndarray:
        """The floor of each unknown, by its kind (:class:`kneedyn.model.assembly.Unknown`)."""
        floor = {Unknown.LENGTH: self.atol_length, Unknown.ANGLE: self.atol_angle, Unknown.FORCE: self.atol_force,
                 Unknown.ABSCISSA: self.atol_length}
        return np.array([floor[Unknown(int(k))] for k in kinds], dtype=np.float64)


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


_COORD_L = int(Unknown.LENGTH)
_COORD_A = int(Unknown.ANGLE)
MULTIPLIER = int(Unknown.FORCE)


@jit_ir
def _newmark_kinematics(S, z, xn, vn, an, c0, c1, h, v, acc):
    """Velocities and accelerations of the body coordinates at z by the Newmark operator."""
    for i in range(S.nq):
        a_new = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
        acc[i] = a_new
        v[i] = vn[i] + 0.5 * h * (an[i] + a_new)


@jit_ir
def _newton_matrix(S, jac, c0, c1, C):
    """K (in ``jac``) -> J = K + 2/h C + 4/h^2 M."""
    nq = S.nq
    for i in range(nq):
        jac[i, i] += S.mass[i] * c0
    if S.has_rate:
        g = 0.5 * c1  # dq'/dq = 2/h
        for i in range(C.shape[0]):
            for j in range(nq):
                jac[i, j] += g * C[i, j]


@jit
def newmark_system(S, X, z, xn, vn, an, c0, c1, h, mags, res, jac, v, acc, Q, C, cs, force, length, rate):
    """Residual ``res`` (n) and Newton matrix ``jac`` (n x n) of the discrete equations at z.
    ``v`` ... ``rate``: work space of the assembly (:func:`kneedyn.model.assembly.assemble`).
    :func:`newton_solve` writes these three lines out (the tests check the Jacobian here)."""
    S = borrowed(S)  # the caller holds S: its tables read without reference counts
    X = borrowed_state(X)
    _newmark_kinematics(S, z, xn, vn, an, c0, c1, h, v, acc)
    assemble(S, X, z, v, acc, mags, res, jac, C, Q, cs, force, length, rate)
    _newton_matrix(S, jac, c0, c1, C)


@jit_ir
def initial_state(S, X, z, mags, acc, zdd, v, a0, Q, C, cs, force, length, rate):
    """Multipliers and accelerations consistent with the equations of motion at rest
    (:func:`consistent_state` at zero velocities). Returns False when the matrix is singular."""
    for i in range(S.nq):
        v[i] = 0.0
    return consistent_state(S, X, z, v.copy(), mags, acc, zdd, v, a0, Q, C, cs, force, length, rate)


#: the largest change of any unknown [m or rad] along the motion in the second difference of
#: the constraints (:func:`_constraint_curvature`): truncation ~ 1e-10 of it, round-off ~ 1e-8
_CURVATURE_STEP = 1e-5


@jit_ir
def _constraint_curvature(S, X, z, vel, K, R0, rhs, Q, C, cs):
    """rhs <- -(the constraints' second time derivative at zero accelerations) in the rows of every
    pair that holds its profiles together, for the motion with body velocities ``vel``: the
    abscissae's rates follow from the velocity constraints (least squares, exact for an admissible
    velocity), and the curvature term from a central second difference of the assembly's own
    constraint rows along (vel, abscissae's rates), evaluated alone (:func:`contact_rows`: the
    same values, without the ligaments, the loads and the tangent). ``K`` and ``R0``: the tangent
    and the residual at (z, vel, zero accelerations), the difference's centre. Q, C, ``cs``: work
    space."""
    n = z.shape[0]
    nq = S.nq
    zd = np.zeros(n)
    for i in range(nq):
        zd[i] = vel[i]
    for k in range(S.ct_law.shape[0]):
        iz = S.ct_z[k]
        if iz < 0 or not pair_constrained(S, X, k):
            continue
        b = 3 * S.ct_body[k]
        # Phi_u u' = -Phi_q v, by the normal equations (3 rows, 2 abscissae)
        a11 = a12 = a22 = r1 = r2 = 0.0
        for r in range(3):
            pv = 0.0
            for j in range(3):
                pv += K[iz + r, b + j] * vel[b + j]
            u1 = K[iz + r, iz + 1]
            u2 = K[iz + r, iz + 2]
            a11 += u1 * u1
            a12 += u1 * u2
            a22 += u2 * u2
            r1 -= u1 * pv
            r2 -= u2 * pv
        det = a11 * a22 - a12 * a12
        zd[iz + 1] = (a22 * r1 - a12 * r2) / det
        zd[iz + 2] = (a11 * r2 - a12 * r1) / det
    big = 0.0
    for i in range(n):
        big = max(big, abs(zd[i]))
    if big == 0.0:
        return
    eps = _CURVATURE_STEP / big
    # the two sides z +- eps zd, at one call site of the (inlined) contact rows: each site costs
    # compile time
    zpm = np.empty((2, n))
    rpm = np.zeros((2, n))
    for i in range(n):
        zpm[0, i] = z[i] + eps * zd[i]
        zpm[1, i] = z[i] - eps * zd[i]
    Kw = np.zeros((1, 1))  # not written: no tangent
    for side in range(2):
        contact_rows(S, X, zpm[side], vel, rpm[side], Kw, C, Q, cs)
    for k in range(S.ct_law.shape[0]):
        iz = S.ct_z[k]
        if iz < 0 or not pair_constrained(S, X, k):
            continue
        for r in range(3):
            rhs[iz + r] = -(rpm[0, iz + r] - 2.0 * R0[iz + r] + rpm[1, iz + r]) / (eps * eps)


@jit_cold
def consistent_state(S, X, z, vel, mags, acc, zdd, v, a0, Q, C, cs, force, length, rate):
    """Multipliers and accelerations consistent with the equations of motion at the positions z
    and body velocities ``vel``.

    The twice-differentiated constraints of the pairs that hold their profiles together read
    C_z z'' = -(their curvature along the motion) (:func:`_constraint_curvature`; 0 at rest);
    a compliant pair's force row, and an open rigid-unilateral pair's N = 0, hold at the
    position level. Together with the equations of motion they fix the coordinates'
    accelerations, the multipliers and the contact abscissae's accelerations. Writes the
    multipliers into z, the coordinates' accelerations into ``acc`` and the whole solution
    (accelerations, multipliers, abscissae's accelerations) into ``zdd``; returns False when the
    matrix is singular. ``v``, ``a0``: work space.
    """
    S = borrowed(S)  # the caller holds S and X: their tables read without reference counts
    X = borrowed_state(X)
    n = z.shape[0]
    nq = S.nq
    for i in range(n):
        if S.kind[i] == MULTIPLIER:
            z[i] = 0.0
    for i in range(nq):
        v[i] = vel[i]
        a0[i] = 0.0
    res = np.zeros(n)
    mat = np.zeros((n, n))
    assemble(S, X, z, v, a0, mags, res, mat, C, Q, cs, force, length, rate)
    rhs = np.zeros(n)
    _constraint_curvature(S, X, z, vel, mat, res, rhs, Q, C, cs)
    for i in range(nq):
        rhs[i] = -res[i]
        for j in range(n):
            if j < nq:
                mat[i, j] = S.mass[i] if i == j else 0.0
            elif S.kind[j] != MULTIPLIER:
                mat[i, j] = 0.0
    for k in range(S.ct_law.shape[0]):
        if not pair_constrained(S, X, k):  # a compliant law's force row holds at the position level: N = F(delta)
            i = S.ct_z[k] + 1
            for j in range(n):
                mat[i, j] = 0.0
            mat[i, S.ct_z[k]] = 1.0
            rhs[i] = -res[i]
    ok = solve_dense(mat, rhs, zdd)
    if not ok:  # the first Newton step then reports the failure
        zdd[:] = np.nan
    for i in range(nq):
        acc[i] = zdd[i]
    for i in range(nq, n):
        if S.kind[i] == MULTIPLIER:
            z[i] = zdd[i]
    return ok


_GO_ON = -1  #: :func:`_newton_increment`: not converged yet


@jit_ir
def _newton_increment(z, res, jac, dz, rtol, atol):
    """One Newton update z <- z + dz, jac dz = -res (``res`` and ``jac`` overwritten) of
    :func:`newton_solve_ga`. Returns (code, info): 0 when every |dz_i| <= rtol |z_i| + atol_i
    (converged), :data:`_GO_ON` when not yet, else a failure status (info: inf for non-finite
    values). :func:`newton_solve` writes the same lines out: the paper's kernel compiles as before
    issue 27 (an IR-inlined helper there measured about 1 s more first compile, within noise)."""
    n = z.shape[0]
    for i in range(n):
        res[i] = -res[i]
    if not solve_dense(jac, res, dz):
        return SINGULAR, 0.0
    done = True
    for i in range(n):
        if not np.isfinite(dz[i]):
            return NONFINITE, np.inf
        if abs(dz[i]) > rtol * abs(z[i]) + atol[i]:
            done = False
        z[i] += dz[i]
    return (0 if done else _GO_ON), 0.0


@jit_inner
def newton_solve(S, X, z, xn, vn, an, h, mags, rtol, atol, max_iter, res, jac, dz, v, acc, Q, C, cs, force, length, rate):
    """Newton-Raphson on the step of length ``h`` [s] from (xn, vn, an); z holds the predictor
    and receives the solution. Returns (code, iterations, info): code 0 when converged, else a
    failure status (info: the largest residual for Newton, inf for non-finite values). The
    discrete equations are those of :func:`newmark_system`, written out here around the one call
    site of the assembly (LLVM inlines it; a second site, for the failure's residual, would
    double this function's code). A kernel gives it one site (the steppers' pieces at load jumps
    share the step's), and the cold paths call it through :func:`trial_step`. LLVM inlines it
    (``jit_inner``): inlined by Numba instead (``jit_ir``), every kernel typed, lowered and
    optimized its own copy, and the adaptive kernels took 50.3-50.8 s against 35.0-38.9 s
    (docs/performance.md, "Session 14")."""
    c0 = 4.0 / (h * h)
    c1 = 4.0 / h
    n = z.shape[0]
    it = 0
    while True:
        _newmark_kinematics(S, z, xn, vn, an, c0, c1, h, v, acc)
        assemble(S, X, z, v, acc, mags, res, jac, C, Q, cs, force, length, rate)
        if it >= max_iter:  # not converged: the residual at the last iterate
            rnorm = 0.0
            for i in range(n):
                rnorm = max(rnorm, abs(res[i]))
            return NEWTON, it, rnorm
        it += 1
        _newton_matrix(S, jac, c0, c1, C)
        for i in range(n):
            res[i] = -res[i]
        if not solve_dense(jac, res, dz):
            return SINGULAR, it, 0.0
        done = True
        for i in range(n):
            if not np.isfinite(dz[i]):
                return NONFINITE, it, np.inf
            if abs(dz[i]) > rtol * abs(z[i]) + atol[i]:
                done = False
            z[i] += dz[i]
        if done:
            return 0, it, 0.0


def generalized_alpha(rho_inf: float) -> np.ndarray:
    """(alpha_m, alpha_f, beta, gamma) of the generalized-alpha method with spectral radius
    ``rho_inf`` at infinite frequency (Chung & Hulbert 1993, J. Appl. Mech. 60:371, eq. 25;
    Arnold & Bruls 2007, Multibody Syst. Dyn. 18:185, eq. 37): alpha_m = (2 rho - 1)/(rho + 1),
    alpha_f = rho/(rho + 1), gamma = 1/2 + alpha_f - alpha_m, beta = (gamma + 1/2)^2/4. At
    rho_inf = 1: (1/2, 1/2, 1/4, 1/2), the trapezoidal rule."""
    am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0)
    af = rho_inf / (rho_inf + 1.0)
    gamma = 0.5 + af - am
    return np.array([am, af, 0.25 * (gamma + 0.5) ** 2, gamma])


@jit_ir
def _ga_kinematics(S, W, h):
    """The generalized-alpha step of ``h`` from (W.xn, W.vn, W.an = q''_n, W.pa = a_n) as affine
    maps of the positions q at its end: v = W.bv + cv (q - q_n), q'' = W.bq + cq (q - q_n), from
    q = q_n + h v_n + h^2 ((1/2 - beta) a_n + beta a), v = v_n + h ((1 - gamma) a_n + gamma a)
    and (1 - alpha_m) a + alpha_m a_n = (1 - alpha_f) q'' + alpha_f q''_n (Arnold & Bruls 2007,
    eq. 23-25, with q'' the true acceleration at t_n+1). Returns (cv, cq): dv/dq = gamma' and
    dq''/dq = beta' = (1 - alpha_m)/(beta h^2 (1 - alpha_f)), the scalar factors of the Newton
    matrix K + gamma' C + beta' M."""
    am = W.ga[0]
    af = W.ga[1]
    beta = W.ga[2]
    gamma = W.ga[3]
    ca = 1.0 / (beta * h * h)  # da/dq
    for i in range(S.nq):
        a0 = -W.vn[i] / (beta * h) - (0.5 - beta) / beta * W.pa[i]  # a at q = q_n
        W.bv[i] = W.vn[i] + h * ((1.0 - gamma) * W.pa[i] + gamma * a0)
        W.bq[i] = ((1.0 - am) * a0 + am * W.pa[i] - af * W.an[i]) / (1.0 - af)
    return gamma * h * ca, (1.0 - am) / (1.0 - af) * ca


@jit_ir
def _ga_advance(S, W, h):
    """After a converged generalized-alpha step of ``h`` to W.z: W.vn, W.an <- v, q'' at its end,
    W.pa <- its a, W.xn <- its positions."""
    cv, cq = _ga_kinematics(S, W, h)
    beta = W.ga[2]
    for i in range(S.nq):
        d = W.z[i] - W.xn[i]
        W.pa[i] = (d - h * W.vn[i]) / (beta * h * h) - (0.5 - beta) / beta * W.pa[i]
        W.vn[i] = W.bv[i] + cv * d
        W.an[i] = W.bq[i] + cq * d
        W.xn[i] = W.z[i]


@jit_ir
def newton_solve_ga(S, W, h, mags, rtol, atol, max_iter):
    """:func:`newton_solve` for the generalized-alpha step of ``h`` [s] from (W.xn, W.vn, W.an,
    W.pa): the same residual (the model's assembly: the equations of motion at t_n+1 and the
    constraints), the velocities and accelerations by :func:`_ga_kinematics`, the Newton matrix
    K + gamma' C + beta' M. W.z holds the predictor and receives the solution. Returns (code,
    iterations, info) as :func:`newton_solve`."""
    cv, cq = _ga_kinematics(S, W, h)
    z, xn, res, jac, dz, v, acc, C = W.z, W.xn, W.res, W.jac, W.dz, W.v, W.acc, W.C
    n = z.shape[0]
    nq = S.nq
    it = 0
    while True:
        for i in range(nq):
            d = z[i] - xn[i]
            v[i] = W.bv[i] + cv * d
            acc[i] = W.bq[i] + cq * d
        assemble(S, W.state, z, v, acc, mags, res, jac, C, W.Q, W.cs, W.force, W.length, W.rate)
        if it >= max_iter:
            rnorm = 0.0
            for i in range(n):
                rnorm = max(rnorm, abs(res[i]))
            return NEWTON, it, rnorm
        it += 1
        for i in range(nq):
            jac[i, i] += S.mass[i] * cq
        if S.has_rate:
            for i in range(C.shape[0]):
                for j in range(nq):
                    jac[i, j] += cv * C[i, j]
        code, info = _newton_increment(z, res, jac, dz, rtol, atol)
        if code != _GO_ON:
            return code, it, info


@jit_ir
def _advance(S, z, xn, vn, an, h):
    """Newmark update of the body coordinates after a step of ``h``: (xn, vn, an) <- new."""
    c0 = 4.0 / (h * h)
    c1 = 4.0 / h
    for i in range(S.nq):
        a_new = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
        vn[i] = vn[i] + 0.5 * h * (an[i] + a_new)
        an[i] = a_new
        xn[i] = z[i]


@jit_inner
def step_work(S, qs, qe, mags, x_start, z, cs):
    """External work over a (sub-)step, trapezoidal in the load; qs <- the load at its end."""
    load_forces(S, z, mags, qe, cs)
    w = 0.0
    for i in range(S.nq):
        w += 0.5 * (qs[i] + qe[i]) * (z[i] - x_start[i])
        qs[i] = qe[i]
    return w



#: the fields of a row of a run's contact events (``RawRun.events``; the result's metadata)
EVENT_FIELDS = ("time_s", "kind", "pair", "gap_m", "approach_m_per_s", "impulse_N_s", "dissipated_J")
LIFT_OFF = 0  #: event kind: a rigid-unilateral pair parts (its N reached 0)
IMPACT_REBOUND = 1  #: an impact after which the bodies part again (restitution e > 0)
IMPACT_CONTACT = 2  #: an impact that ends in contact (e = 0, or a rebound slower than SETTLE_SPEED)
#: more events than this within one step of the grid is chatter: the run stops, its rows kept
EVENTS_PER_STEP = 50


@jit_ir
def _event_value(S, X, k, z):
    """What crosses zero at pair ``k``'s next event: N while in contact, the gap while apart."""
    if X.ct_open[k] == 0:
        return z[S.ct_z[k]]
    return pair_gap_rate(S, k, z, z)[0]


@jit_inner
def _event_value_now(S, W, k, consistent):
    """:func:`_event_value` at the trial solution W.z; with ``consistent``, N of a closed pair is
    the multiplier consistent with W.z and its velocities W.v (:func:`consistent_state`) rather
    than the trapezoidal rule's own, whose error after one step from a consistent start shifts
    the lift-off (the adaptive stepper's steps are long)."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    if consistent and W.state.ct_open[k] == 0:
        zc = W.z.copy()
        consistent_state(S, W.state, zc, W.v.copy(), W.mags, np.empty(S.nq), np.empty(zc.shape[0]), W.v, W.acc, W.Q, W.C, W.cs,
                         W.force, W.length, W.rate)
        return zc[S.ct_z[k]]
    return _event_value(S, W.state, k, W.z)


#: a piece of a step shorter than this fraction of dt is a Taylor step, x + s v + s^2/2 a, with
#: the abscissae of its start and consistent multipliers: Newmark's acceleration 4/s^2 (x - x_n) - ... would
#: carry a round-off of 4 eps |x| / s^2 (4e-3 m/s^2 at s = 1e-7 s), and its O(s^3) error is far
#: below the step's own
_SHORT = 1e-3


@jit_cold
def trial_step(S, W, zs, t0, s, rtol, atol, max_iter, dt):
    """The Newmark step of length ``s`` from the step start (W.xn, W.vn, W.an; the algebraic
    unknowns ``zs``) at time t0, into W.z (a Taylor step below ``_SHORT`` dt). The multipliers'
    Newton floors grow as (dt/s)^2, as the round-off of the inertia term does. Returns (code,
    iterations, info)."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    z = W.z
    nq = S.nq
    for i in range(z.shape[0]):
        z[i] = zs[i]
    for i in range(nq):
        z[i] = W.xn[i] + s * W.vn[i] + 0.5 * s * s * W.an[i]
    load_magnitudes(S, t0 + s, W.mags)
    if s < _SHORT * dt:  # the multipliers: consistent with the Taylor state (a load may have jumped at t0)
        vel = np.empty(nq)
        for i in range(nq):
            vel[i] = W.vn[i] + s * W.an[i]
        consistent_state(S, W.state, z, vel, W.mags, np.empty(nq), np.empty(z.shape[0]), W.v, W.acc, W.Q, W.C, W.cs, W.force,
                         W.length, W.rate)
        return 0, 0, 0.0
    floors = atol.copy()
    grow = max(1.0, (dt / s) ** 2)
    for i in range(z.shape[0]):
        if S.kind[i] == MULTIPLIER:
            floors[i] *= grow
    return newton_solve(S, W.state, z, W.xn, W.vn, W.an, s, W.mags, rtol, floors, max_iter, W.res, W.jac, W.dz, W.v, W.acc,
                        W.Q, W.C, W.cs, W.force, W.length, W.rate)


@jit_ir
def advance_piece(S, W, s, dt):
    """(W.xn, W.vn, W.an) <- the state after the piece of length ``s`` just solved by :func:`trial_step`."""
    if s >= _SHORT * dt:
        _advance(S, W.z, W.xn, W.vn, W.an, s)
        return
    for i in range(S.nq):
        W.xn[i] = W.z[i]
        W.vn[i] += s * W.an[i]


@jit_ir
def illinois_point(lo, flo, hi, fhi):
    """The next trial of the Illinois variant of regula falsi on the bracket (lo, hi), whose
    values flo >= 0 > fhi: the secant's root, or the midpoint should it fall outside."""
    s = hi - fhi * (hi - lo) / (fhi - flo)
    if not (s > lo and s < hi):
        s = 0.5 * (lo + hi)
    return s


@jit_ir
def illinois_update(lo, flo, hi, fhi, side, s, f):
    """The bracket after the value f at s (f < 0 replaces hi, else lo); the end kept twice in a
    row has its value halved (Illinois), which keeps the convergence superlinear. Returns (lo,
    flo, hi, fhi, side)."""
    if f < 0.0:
        hi = s
        fhi = f
        if side == -1:
            flo *= 0.5
        side = -1
    else:
        lo = s
        flo = f
        if side == 1:
            fhi *= 0.5
        side = 1
    return lo, flo, hi, fhi, side


@jit_cold
def _locate(S, W, k, zs, t0, h, f0, f1, rtol, atol, max_iter, dt, consistent):
    """The time s in (0, h] after t0 where pair ``k``'s event value (:func:`_event_value`) crosses
    zero, by the Illinois variant of regula falsi on the step length: f0 >= 0 at the start, f1 < 0
    at h. Returns (code, s), s on the side not yet crossed (N >= 0 in contact, the gap >= 0 apart);
    a failed trial's (code, info)."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    lo = 0.0
    hi = h
    flo = max(f0, 0.0)
    fhi = f1
    side = 0
    tol = atol[S.ct_z[k]] if W.state.ct_open[k] == 0 else 1e-13
    if f0 <= tol:
        # the start lies on the event's surface (another event just happened there: a rebound
        # leaves the gap at 0): the crossing sought is the next one, after the value has been
        # positive; halving the step finds a positive value, or none (no opening at all: the
        # event is at the start)
        found = False
        s = h
        for _ in range(40):
            s *= 0.5
            code, it, info = trial_step(S, W, zs, t0, s, rtol, atol, max_iter, dt)
            if code != 0:
                return code, info
            f = _event_value_now(S, W, k, consistent)
            if f > tol:
                lo = s
                flo = f
                found = True
                break
            if f < 0.0:
                hi = s
                fhi = f
        if not found:
            return 0, 0.0
    for _ in range(80):
        s = illinois_point(lo, flo, hi, fhi)
        code, it, info = trial_step(S, W, zs, t0, s, rtol, atol, max_iter, dt)
        if code != 0:
            return code, info
        f = _event_value_now(S, W, k, consistent)
        lo, flo, hi, fhi, side = illinois_update(lo, flo, hi, fhi, side, s, f)
        if 0.0 <= f <= tol:
            break
        if hi - lo <= 1e-12 * dt:
            break
    return 0, lo


@jit_ir
def _record(EV, nev, t, kind, k, g, approach, impulse, loss):
    if nev < EV.shape[0]:
        EV[nev, 0] = t
        EV[nev, 1] = kind
        EV[nev, 2] = k
        EV[nev, 3] = g
        EV[nev, 4] = approach
        EV[nev, 5] = impulse
        EV[nev, 6] = loss
    return nev + 1


@jit_lazy(int64)
def _restart(S, W, t, EV, nev):
    """Consistent accelerations and multipliers after an event at t (:func:`consistent_state`); a
    pair that would have to pull there parts at once (its lift-off recorded). The loads take their
    right limits: the motion goes on from t (an event may fall on a load's jump)."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    load_magnitude_limits(S, t, W.left, W.mags)
    for _ in range(S.ct_law.shape[0] + 1):
        consistent_state(S, W.state, W.z, W.vn, W.mags, W.an, W.dz, W.v, W.acc, W.Q, W.C, W.cs, W.force, W.length, W.rate)
        again = False
        for k in range(S.ct_law.shape[0]):
            if S.ct_law[k] == ContactLaw.RIGID_UNILATERAL and W.state.ct_open[k] == 0 and W.z[S.ct_z[k]] < 0.0:
                W.state.ct_open[k] = 1
                nev = _record(EV, nev, t, LIFT_OFF, k, 0.0, -pair_gap_rate(S, k, W.z, W.vn)[1], 0.0, 0.0)
                again = True
        if not again:
            break
    return nev


@jit_lazy(int64)
def _part_at_start(S, W, EV, nev):
    """A rigid-unilateral pair that would pull at the start state W.z (at rest) parts at once: the
    state restarts consistent (:func:`_restart`) from W.xn = W.z, W.vn = 0, and W.a0 takes the
    accelerations. Returns the number of events."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    pulls = False
    for k in range(S.ct_law.shape[0]):
        if S.ct_law[k] == ContactLaw.RIGID_UNILATERAL and W.z[S.ct_z[k]] < 0.0:
            pulls = True
    if pulls:
        for i in range(S.nq):
            W.xn[i] = W.z[i]
            W.vn[i] = 0.0
        nev = _restart(S, W, 0.0, EV, nev)
        for i in range(S.nq):
            W.a0[i] = W.an[i]
    return nev


@jit_lazy(Tuple((int64, float64, int64)))
def first_event(S, W, zs, t0, h, rtol, atol, max_iter, dt, consistent):
    """The earliest crossing within the step of length ``h`` from t0, whose solution W.z has just
    converged from (W.xn, W.vn, W.an; algebraic unknowns ``zs``), of the rigid-unilateral pairs'
    event values (:func:`_event_value`), located by :func:`_locate`. Returns (code, s, pair):
    pair -1 when none crossed; W.z is kept; a failed trial's (code, info, -1). ``consistent``:
    N by :func:`_event_value_now`'s consistent multiplier (the adaptive stepper)."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    first = -1
    s_first = h
    for k in range(S.ct_law.shape[0]):
        if S.ct_law[k] != ContactLaw.RIGID_UNILATERAL:
            continue
        f1 = _event_value_now(S, W, k, consistent)
        if W.state.ct_open[k] == 0:
            if f1 >= -atol[S.ct_z[k]]:
                continue
        elif f1 >= -1e-12:
            continue
        f0 = _event_value(S, W.state, k, zs)
        zend = W.z.copy()
        code, s = _locate(S, W, k, zs, t0, h, f0, f1, rtol, atol, max_iter, dt, consistent)
        for i in range(zend.shape[0]):  # element by element: a slice assignment compiles its shape error's text
            W.z[i] = zend[i]
        if code != 0:
            return code, s, -1
        if first < 0 or s < s_first:
            first = k
            s_first = s
    return 0, s_first, first


@jit_ir
def normal_mobility(S, k, z):
    """Pair ``k``'s common normal (nx, ny) and moment arm at z, and w = G M^-1 G^T, the inverse
    of the mass its body shows along the normal (what an impulse p changes the normal rate by:
    p w)."""
    b = 3 * S.ct_body[k]
    nx, ny, arm = pair_normal_arm(S, k, z)
    return nx, ny, arm, (nx * nx + ny * ny) / S.mass[b] + arm * arm / S.mass[b + 2]


@jit_ir
def add_normal_impulse(S, k, vel, p, nx, ny, arm):
    """The body velocities ``vel`` after an impulse p [N s] along pair ``k``'s common normal."""
    b = 3 * S.ct_body[k]
    vel[b] += p * nx / S.mass[b]
    vel[b + 1] += p * ny / S.mass[b + 1]
    vel[b + 2] += p * arm / S.mass[b + 2]


@jit_lazy(int64)
def apply_event(S, W, k, t, EV, nev):
    """Pair ``k``'s event at time t, the state (W.z, W.xn, W.vn) on its surface: a lift-off opens
    the pair (N = 0 from then on); an impact applies Newton's impact law along the common normal
    (:func:`kneedyn.model.contact.impact_impulse`) to W.vn and closes the pair, or leaves it open
    to rebound. The event is recorded, and the multipliers and accelerations restart consistent
    (:func:`_restart`). Returns the number of events."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    g, approach = pair_gap_rate(S, k, W.z, W.vn)
    if W.state.ct_open[k] == 0:
        W.state.ct_open[k] = 1
        nev = _record(EV, nev, t, LIFT_OFF, k, g, approach, 0.0, 0.0)
    else:
        nx, ny, arm, w = normal_mobility(S, k, W.z)
        approach = max(approach, 0.0)
        e = S.ct_par[k, PAR_RESTITUTION]
        kind = IMPACT_REBOUND
        if e * approach < SETTLE_SPEED:
            e = 0.0
            kind = IMPACT_CONTACT
            W.state.ct_open[k] = 0
        p, loss = impact_impulse(e, approach, w)
        add_normal_impulse(S, k, W.vn, p, nx, ny, arm)
        nev = _record(EV, nev, t, kind, k, g, approach, p, loss)
    return _restart(S, W, t, EV, nev)


@jit_lazy(Tuple((int64, float64, int64, float64, int64, float64)))
def _contact_events(S, W, Z, step, t0, t1, fresh, rtol, atol, max_iter, dt, EV, nev, consistent):
    """The lift-offs and impacts of the rigid-unilateral pairs within the step (t0, t1), whose
    solution W.z has just converged from the start (W.xn, W.vn, W.an; algebraic unknowns W.zs,
    copied from row ``step`` of Z when ``fresh``).

    While some pair's event value (N in contact, the gap apart) has crossed zero at the step's
    end, the earliest crossing is located (:func:`first_event`), the step is taken to it, the
    event applied there (:func:`apply_event`), and the rest of the step is solved. W.qs holds
    the loads' generalized force at the start (the external work of the pieces), unless
    ``fresh`` (a step not split by load jumps: it is computed here, at the first event). Returns (code, info, nev, h of the
    last piece (0: the step ended on an event), iterations, external work of the earlier pieces).
    ``consistent``: N by the multiplier consistent with each trial state (:func:`first_event`),
    for a step W.z of another rule than the trapezoidal trials' (generalized-alpha).
    """
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    zs = W.zs
    if fresh:  # a step not split by load jumps starts at its row
        for i in range(zs.shape[0]):
            zs[i] = Z[step, i]
    its = 0
    work = 0.0
    h = t1 - t0
    for _ in range(EVENTS_PER_STEP):
        if h <= 0.0:
            return 0, 0.0, nev, 0.0, its, work
        code, s_first, first = first_event(S, W, zs, t0, h, rtol, atol, max_iter, dt, consistent)
        if code != 0:
            return code, s_first, nev, h, its, work
        if first < 0:
            return 0, 0.0, nev, h, its, work
        if fresh:  # the loads at the step's start (right limits), for the external work of its pieces
            load_magnitude_limits(S, t0, W.left, W.right)
            load_forces(S, W.xn, W.right, W.qs, W.cs)
            fresh = False
        # the step to the event
        if s_first > 0.0:
            code, it, info = trial_step(S, W, zs, t0, s_first, rtol, atol, max_iter, dt)
            its += it
            if code != 0:
                return code, info, nev, h, its, work
            work += step_work(S, W.qs, W.qe, W.mags, W.xn, W.z, W.cs)
            advance_piece(S, W, s_first, dt)
            update_contact_memory(S, W.state, W.z, W.vn)
        else:
            for i in range(zs.shape[0]):
                W.z[i] = zs[i]
        t0 += s_first
        nev = apply_event(S, W, first, t0, EV, nev)
        for i in range(W.z.shape[0]):
            zs[i] = W.z[i]
        h = t1 - t0
        code, it, info = trial_step(S, W, zs, t0, h, rtol, atol, max_iter, dt)
        its += it
        if code != 0:
            return code, info, nev, h, its, work
        if h < _SHORT * dt:  # the step ends (nearly) on the event: a Taylor step to its end
            work += step_work(S, W.qs, W.qe, W.mags, W.xn, W.z, W.cs)
            advance_piece(S, W, h, dt)
            h = 0.0
    return CHATTER, 0.0, nev, h, its, work


@jit_ir
def check_stops(S, z, unilateral):
    """The stops a step's solution ``z`` calls for, as both drivers test them before its row is
    written: a contact point outside its profile's domain (:data:`~kneedyn.solve.status.DOMAIN`,
    info 2 c + side for pair c, side 0 its femoral profile, 1 the other, which the facade names
    from the model's elements: :func:`kneedyn.simulate.domain_exit`), then, with ``unilateral``,
    a rigid pair that would pull (:data:`~kneedyn.solve.status.TENSION`, info its N [N]).
    Returns (code, info); code 0: the run goes on."""
    side = check_contacts(S, z)
    if side != 0:
        return DOMAIN, float(side - 1)
    if unilateral:
        for k in range(S.ct_law.shape[0]):
            if S.ct_law[k] == ContactLaw.RIGID and z[S.ct_z[k]] < 0.0:
                return TENSION, z[S.ct_z[k]]
    return 0, 0.0


@jit_ir
def turning_point(angle, start, least, row_least, row, turn_tol):
    """The turning-point test of both drivers on the flexing body's angle ``angle`` [rad] at
    ``row`` (``start``: its value at the first row): the end of the extension phase is the row
    of least angle, confirmed once the angle has risen ``turn_tol`` [rad] above it (after the
    knee has extended by ``turn_tol``). Returns (least angle, its row, the turning row or -1)."""
    if angle < least:
        return angle, row, -1
    if angle - least > turn_tol and start - least > turn_tol:
        return least, row_least, row_least
    return least, row_least, -1


class Work(NamedTuple):
    """A run's work space and state (:func:`new_work`, made by the stepper's caller once per run)."""

    z: np.ndarray  #: unknowns (n)
    res: np.ndarray  #: residual (n)
    jac: np.ndarray  #: Newton matrix (n, n)
    dz: np.ndarray  #: Newton increment (n)
    v: np.ndarray  #: assembly: velocities (nq)
    acc: np.ndarray  #: assembly: accelerations (nq)
    Q: np.ndarray  #: assembly: generalized forces (nq)
    C: np.ndarray  #: assembly: dR/dq' (n, nq)
    cs: np.ndarray  #: assembly: bodies' (cos, sin) (n_body, 2)
    force: np.ndarray  #: force elements' tension (n_force)
    length: np.ndarray
    rate: np.ndarray
    vel: np.ndarray  #: converged velocities (nq)
    a0: np.ndarray  #: initial accelerations (nq)
    xn: np.ndarray  #: Newmark state at the step's start (nq)
    vn: np.ndarray
    an: np.ndarray
    mags: np.ndarray  #: load magnitudes (n_load)
    left: np.ndarray  #: load limits at a jump (n_load)
    right: np.ndarray
    qs: np.ndarray  #: external work bookkeeping (nq)
    qe: np.ndarray
    qj: np.ndarray
    zs: np.ndarray  #: the unknowns at the start of a step's last piece (contact events) (n)
    pa: np.ndarray  #: generalized-alpha: the acceleration-like variable a of the step's start (nq)
    bv: np.ndarray  #: generalized-alpha: the step's affine kinematics, v = bv + cv (q - q_n) (nq)
    bq: np.ndarray  #: generalized-alpha: q'' = bq + cq (q - q_n) (nq)
    ga: np.ndarray  #: generalized-alpha: (alpha_m, alpha_f, beta, gamma) (:func:`generalized_alpha`) (4)
    state: RunState  #: the run's state: the pairs' modes and impact memories (:class:`~kneedyn.model.assembly.RunState`)


#: a :class:`Work` as borrowed views (:func:`~kneedyn.model.assembly.borrowed`), while the caller holds it
borrowed_work = borrowed_array


@jit
def new_work(S, z0, nf, nl):
    """A run's work space (:class:`Work`), from the state z0, for ``nf`` force elements and ``nl``
    body loads; its :class:`~kneedyn.model.assembly.RunState` at the start (every pair in contact,
    no impact remembered). ``S`` is only read."""
    n = z0.shape[0]
    nq = S.nq
    return Work(z0.copy(), np.zeros(n), np.zeros((n, n)), np.zeros(n), np.zeros(nq), np.zeros(nq), np.zeros(nq),
                np.zeros((n, nq)), np.zeros((nq // 3, 2)), np.zeros(nf), np.zeros(nf), np.zeros(nf), np.zeros(nq),
                np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros(nl), np.zeros(nl), np.zeros(nl),
                np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros(n), np.zeros(nq), np.zeros(nq), np.zeros(nq),
                np.zeros(4), new_run_state(S))


def fixed_stepper(S, genalpha: bool = False):
    """The fixed-step kernel: :func:`newmark_run`, or with ``genalpha`` :func:`genalpha_run` (a
    system with a rigid-unilateral pair compiles its contact events' code, :data:`EVENT_CODE`, at
    the start of its first run, where the kernel first calls it)."""
    return genalpha_run if genalpha else newmark_run


def call_kernel(kernel, *args):
    """``kernel(*args)`` from Python: when a lazy function it calls (the contact events' code)
    could not be compiled, the error that stopped it rather than the kernel's RuntimeError saying so
    (:func:`kneedyn._jit.raise_bind_error`)."""
    clear_bind_error()
    try:
        return kernel(*args)
    except RuntimeError:
        raise_bind_error()
        raise


#: the compiled functions a run with contact events calls besides its kernel (each :data:`jit_lazy`,
#: compiled at its first call; the compile announcement asks whether they are cached)
EVENT_CODE = (_part_at_start, _contact_events, _restart, first_event, apply_event)


def _make_run(genalpha: bool = False):
    """:func:`newmark_run` with the paper's rule or the generalized-alpha method (``genalpha``).
    Numba compiles every function a kernel may call, whether or not a run takes that branch;
    ``GENALPHA`` is a closure constant, so Numba prunes its branches before typing: the paper's
    rule never compiles :func:`newton_solve_ga`. The rigid-unilateral pairs' contact events
    (:func:`_contact_events`, :func:`_part_at_start`) are lazy functions (:data:`kneedyn._jit.jit_lazy`):
    the kernel calls them through slots, so a model without such a pair never compiles them, and
    one with them compiles them once, at the first call, not a second kernel (docs/performance.md, "Session 19").

    Generalized-alpha (``genalpha``; its parameters in W.ga, :func:`generalized_alpha`): every
    step of the grid is the generalized-alpha step (:func:`newton_solve_ga`), its variable a
    carried in W.pa and started at the consistent acceleration. The pieces of a step split by a
    load jump inside it up to the jump, and every piece of a step split by
    contact events (:func:`_contact_events`), are the trapezoidal rule's; after a jump a restarts
    at the acceleration after it, after an event at the acceleration consistent with the
    equations of motion at the step's end. The events are found and located on the multiplier
    consistent with each state (as the adaptive stepper's), which the two rules share to their
    truncation error (docs/model.md, "Generalized-alpha")."""
    GENALPHA = genalpha

    @jit
    def newmark_run(S, W, dt, nsteps, i_angle, alpha_stop, stop_turning, turn_tol, unilateral, rtol, atol, max_iter,
                    Z, V, A, LF, LL, LR, IT, LD, WE, EV):
        """Integrate from the state W.z at rest (``W``: :func:`new_work`, which the caller holds for the
        whole run: the stepper reads it through borrowed views) for ``nsteps`` steps of ``dt`` [s].

        Outputs are written row by row into Z (n+1, n), V, A (n+1, nq), LF, LL, LR (n+1, n_force:
        tension, length, rate), IT (n+1), LD (n+1, n_load: the load magnitudes) and WE (the work of
        the steps split at load jumps or contact events, NaN elsewhere), EV (capacity, 7) the contact
        events (:data:`EVENT_FIELDS`). Returns ``(status, last_row, step_of_failure, info, turning_row,
        number of events)``; a domain stop's info is its pair and side (:func:`check_stops`).

        The stop conditions watch the angle ``z[i_angle]`` (the flexing body's rotation, for the knee
        the tibial alpha; the caller takes its index from the unknowns' kinds). The turning point
        is the end of the extension phase (:func:`turning_point`): the row of least alpha, confirmed
        once alpha has risen ``turn_tol`` [rad] above it (after the knee has extended by
        ``turn_tol``). The hysteresis keeps the fast anterior-posterior rocking that rides on the
        extension from being taken for the reversal. ``turning_row`` is -1 when none was confirmed.
        """
        b = borrowed_array
        S = borrowed(S)
        W = borrowed_work(W)
        X = W.state  # the run's contact modes and memories (written here, never S)
        atol = b(atol)
        Z, V, A, LF, LL, LR, IT, LD, WE, EV = b(Z), b(V), b(A), b(LF), b(LL), b(LR), b(IT), b(LD), b(WE), b(EV)
        nev = np.int64(0)  # not the literal 0: a literal's first typing would compile every callee taking nev twice
        consistent_events = np.bool_(GENALPHA)  # not a literal: one compile of the events' code for both rules
        z, res, jac, dz, wv, wacc, wQ, wC, cs = W.z, W.res, W.jac, W.dz, W.v, W.acc, W.Q, W.C, W.cs
        force, length, rate, vel, acc, xn, vn, an = W.force, W.length, W.rate, W.vel, W.a0, W.xn, W.vn, W.an
        mags, left, right, qs, qe, qj = W.mags, W.left, W.right, W.qs, W.qe, W.qj
        n = z.shape[0]
        nq = S.nq
        nf = LF.shape[1]
        nl = LD.shape[1]
        load_magnitudes(S, 0.0, mags)
        initial_state(S, X, z, mags, acc, dz, wv, wacc, wQ, wC, cs, force, length, rate)
        if S.has_unilateral:  # a rigid-unilateral pair that would pull at the start parts at once
            nev = _part_at_start(S, W, EV, nev)
        if GENALPHA:
            for i in range(nq):
                W.pa[i] = acc[i]
        for i in range(nq):
            vel[i] = 0.0
        element_state(S, z, vel, cs, force, length, rate)
        for i in range(n):
            Z[0, i] = z[i]
        for i in range(nq):
            V[0, i] = 0.0
            A[0, i] = acc[i]
        for k in range(nf):
            LF[0, k] = force[k]
            LL[0, k] = length[k]
            LR[0, k] = rate[k]
        IT[0] = 0
        for k in range(nl):
            LD[0, k] = mags[k]
        c0_dt = 4.0 / (dt * dt)
        c1_dt = 4.0 / dt
        alpha_min = z[i_angle]
        row_min = 0
        turn_row = -1
        eps = 1e-9 * dt
        WE[0] = np.nan
        jump = next_load_jump(S, 0.0, eps)
        for step in range(nsteps):
            t = (step + 1) * dt
            load_magnitudes(S, t, mags)
            for i in range(nq):
                xn[i] = Z[step, i]
                vn[i] = V[step, i]
                an[i] = A[step, i]
            # A load jump inside the step (a pulse whose ends are not on the time grid) is stepped
            # onto exactly, which keeps the scheme second order: the step's pieces up to each jump end
            # on the loads' left limits, and then the accelerations take the jump of the external
            # load (M da = dQ_ext), so that the trapezoidal impulse on both sides is exact. A jump
            # on a grid point needs none of this: there the load takes the mean of its limits. The
            # pieces are solved at the step's own Newton site: the kernel holds one inlined copy of
            # the iteration and the assembly (a second, for the pieces, cost its compile seconds).
            h = dt
            c0 = c0_dt
            c1 = c1_dt
            its = 0
            substep = False
            work = 0.0
            t_cur = step * dt
            if jump < t - eps:
                load_forces(S, xn, LD[step], qs, cs)
                for i in range(nq, n):
                    z[i] = Z[step, i]
            while True:
                piece = jump < t - eps  # a piece that ends on a load jump inside the step
                if piece:
                    h = jump - t_cur
                    load_magnitude_limits(S, jump, left, right)
                    piece_mags = left
                else:
                    if substep:  # the step's last piece, from the last jump
                        if GENALPHA:  # a restarts at the acceleration after the jump
                            for i in range(nq):
                                W.pa[i] = an[i]
                        for i in range(n):
                            W.zs[i] = z[i]
                        h = t - t_cur
                        c0 = 4.0 / (h * h)
                        c1 = 4.0 / h
                    if jump <= t + eps:  # on this grid point: handled by the mean of the limits
                        jump = next_load_jump(S, t, eps)
                    # algebraic unknowns: quadratic extrapolation (the contact points rock fast); the
                    # multipliers from every other station, because the trapezoidal rule leaves a
                    # period-2-dt ripple on them that extrapolating neighbours would amplify. A good
                    # predictor saves the second Newton iteration in most steps.
                    # After pieces, the last one's solution is the predictor.
                    if not substep:
                        for i in range(nq, n):
                            if S.kind[i] == MULTIPLIER:
                                if step >= 5:
                                    z[i] = 3.0 * Z[step - 1, i] - 3.0 * Z[step - 3, i] + Z[step - 5, i]
                                else:
                                    z[i] = Z[step, i]
                            elif step >= 2:
                                z[i] = 3.0 * Z[step, i] - 3.0 * Z[step - 1, i] + Z[step - 2, i]
                            else:
                                z[i] = Z[step, i]
                    piece_mags = mags
                for i in range(nq):  # the coordinates' predictor, of the piece or of the step
                    z[i] = xn[i] + h * vn[i] + 0.5 * h * h * an[i]
                # the Newton iteration with the assembly inlined: the hot loop (same speed as the
                # iteration written out here before, measured: docs/performance.md)
                if GENALPHA and not piece:  # a closure constant: the paper's rule never compiles the generalized-alpha step
                    code, it, info = newton_solve_ga(S, W, h, mags, rtol, atol, max_iter)
                else:
                    code, it, info = newton_solve(S, X, z, xn, vn, an, h, piece_mags, rtol, atol, max_iter, res, jac, dz, wv,
                                                  wacc, wQ, wC, cs, force, length, rate)
                if code != 0:
                    return code, step, step + 1, info, turn_row, nev
                if not piece:
                    break
                # the piece ends on the jump: its work, the state there, then the jump of the loads
                its += it
                work += step_work(S, qs, qe, left, xn, z, cs)
                _advance(S, z, xn, vn, an, h)
                update_contact_memory(S, X, z, vn)
                for k in range(left.shape[0]):
                    right[k] -= left[k]
                load_forces(S, z, right, qj, cs)
                for i in range(nq):
                    an[i] += qj[i] / S.mass[i]
                    qs[i] += qj[i]
                t_cur = jump
                jump = next_load_jump(S, jump, eps)
                substep = True
            split = False  # the step was split at contact events
            if S.has_unilateral:  # the contact events (lazy: compiled at the first call)
                nev0 = nev
                code, info, nev, h_last, its2, work2 = _contact_events(S, W, Z, step, t - h, t, not substep, rtol, atol,
                                                                       max_iter, dt, EV, nev, consistent_events)
                its += its2
                if code != 0:
                    return code, step, step + 1, info, turn_row, nev
                if nev > nev0:  # the step was split at its events: its last piece is h_last long
                    substep = True
                    split = True
                    work += work2
                    h = h_last
                    if h > 0.0:
                        c0 = 4.0 / (h * h)
                        c1 = 4.0 / h
                if nev >= EV.shape[0]:
                    return CHATTER, step, step + 1, 0.0, turn_row, nev
            code, info = check_stops(S, z, unilateral)
            if code != 0:
                return code, step, step + 1, info, turn_row, nev
            for i in range(n):
                Z[step + 1, i] = z[i]
            if substep:
                work += step_work(S, qs, qe, mags, xn, z, cs)
                WE[step + 1] = work
            else:
                WE[step + 1] = np.nan
            if GENALPHA and not split:
                _ga_advance(S, W, h)
                for i in range(nq):
                    A[step + 1, i] = an[i]
                    V[step + 1, i] = vn[i]
                    vel[i] = vn[i]
            elif h > 0.0:
                for i in range(nq):
                    a_new = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
                    A[step + 1, i] = a_new
                    V[step + 1, i] = vn[i] + 0.5 * h * (an[i] + a_new)
                    vel[i] = V[step + 1, i]
            else:  # the step ended on a contact event: its state is the event's restart
                for i in range(nq):
                    A[step + 1, i] = an[i]
                    V[step + 1, i] = vn[i]
                    vel[i] = vn[i]
            if GENALPHA and split:  # a and q'' restart at the acceleration consistent with the step's end
                zc = z.copy()
                consistent_state(S, X, zc, vel, mags, W.pa, dz, wv, wacc, wQ, wC, cs, force, length, rate)
                for i in range(nq):
                    A[step + 1, i] = W.pa[i]
            # element outputs at the converged state, and the contacts' memory of impacts
            element_state(S, z, vel, cs, force, length, rate)
            update_contact_memory(S, X, z, vel)
            for k in range(nf):
                LF[step + 1, k] = force[k]
                LL[step + 1, k] = length[k]
                LR[step + 1, k] = rate[k]
            IT[step + 1] = its + it
            for k in range(nl):
                LD[step + 1, k] = mags[k]
            if turn_row < 0:
                alpha_min, row_min, turn_row = turning_point(z[i_angle], Z[0, i_angle], alpha_min, row_min, step + 1, turn_tol)
                if turn_row >= 0 and stop_turning:
                    return TURN, turn_row, -1, 0.0, turn_row, nev
            if z[i_angle] <= alpha_stop:
                return FLEX, step + 1, -1, 0.0, turn_row, nev
        return END, nsteps, -1, 0.0, turn_row, nev


    return newmark_run


#: the fixed-step stepper, the paper's rule (with the contact events of a rigid-unilateral pair,
#: compiled when such a run first needs them: :data:`EVENT_CODE`)
newmark_run = _make_run()
#: the generalized-alpha stepper (the same kernel's signature; W.ga holds the method's parameters)
genalpha_run = _make_run(True)
