"""Error-controlled steps for the paper's method: the same Newmark step, its length chosen.

Each step is the average-acceleration Newmark step with Newton-Raphson of :mod:`.newmark`
(:func:`kneedyn.solve.newmark.newton_solve`: the same discrete equations, the same assembly,
the same iteration as the fixed steps' sub-steps); only its length h varies.

- **Estimate.** After a step converges its local error is the Zienkiewicz-Xie estimate, the
  difference between the Newmark displacement and a third-order Taylor expansion; for
  beta = 1/4, e_i = (beta - 1/6) h^2 (a_i,n+1 - a_i,n) = h^3/12 x_i^(3) + O(h^4) (Zienkiewicz &
  Xie, Earthq. Eng. Struct. Dyn. 20 (1991) 871-887), in m for the translations and rad for the
  rotations. x^(3) is taken from the positions' third divided difference (:func:`_local_error`):
  a constrained body's accelerations carry the trapezoidal rule's period-2 ripple.
- **Control.** A step with max_i |e_i| > tol is rejected and retried shorter; after an accepted
  one the next length is h 0.9 (tol / err)^(1/3), at most 1.5 h (:data:`CONTROL`).
- **Consistent start of every step** (:func:`restart`): the normal velocity of each rigid pair
  is set to the trapezoidal rule's own offset for the next step, and the accelerations and
  multipliers to those consistent with the equations of motion. The rows record them.
- **Landing.** Steps land exactly on the loads' jumps (the step ends on the left limits and the
  motion restarts consistent with the right ones), on the end time and on the flexion limit
  (regula falsi on the step's length). The rigid-unilateral contact's lift-offs (located on the
  consistent N) and impacts end a step where they happen
  (:func:`kneedyn.solve.newmark.first_event`, :func:`kneedyn.solve.newmark.apply_event`); an
  impact writes two rows at its time, before the impulse and after it.
"""

from __future__ import annotations

import numpy as np

from numba.core.types import Tuple, float64, int64

from .._jit import jit, jit_cold, jit_inner, jit_ir, jit_lazy
from ..model.assembly import (borrowed, borrowed_array, element_state, load_forces, load_magnitude_limits, load_magnitudes,
                              next_load_jump, pair_constrained, pair_gap_rate, update_contact_memory)
from ..model.contact import impact_impulse
from .newmark import (EVENTS_PER_STEP, MULTIPLIER, add_normal_impulse, advance_piece, apply_event, borrowed_work, check_stops,
                      consistent_state, first_event, illinois_point, illinois_update, initial_state, newton_solve,
                      normal_mobility, step_work, trial_step, turning_point)
from .status import CHATTER, END, FLEX, TURN
#: the returned status when the output arrays are full (the caller enlarges them and reruns)
FULL = -1
#: the default local error per step [m or rad]: with it every paper case stays within 0.01 deg
#: of flexion and 0.5 % of the peak forces of the reference (tests/integration/test_adaptive.py)
DEFAULT_TOL = 2e-8
#: the step controller (``control`` of :func:`adaptive_run`): the safety factor on the proposed
#: step; the largest growth after an accepted step; the largest reduction after a rejected one; a
#: proposal between the next two factors keeps the step; 1 to control the error per unit step
#: (err h0 / h) instead of per step. Measured on the paper's cases (docs/performance.md): a
#: growth of 2 rejected twice as many steps as 1.5, and a dead band (0.8, 1.25) only cost
#: rejections, as every step restarts consistent anyway
CONTROL = (0.9, 1.5, 0.2, 1.0, 1.0, 0.0)
#: the fields of the run's step statistics (``ST``)
STAT_FIELDS = ("accepted", "rejected", "smallest_step_s", "largest_step_s", "time_s", "rejected_iterations")


def adaptive_stepper(S):
    """The adaptive kernel: :func:`adaptive_run` (a system with a rigid-unilateral pair compiles its
    contact events' code, :data:`EVENT_CODE`, at its first run's first event check)."""
    return adaptive_run


@jit_inner
def _write_row(S, W, r, t, its, work, T, Z, V, A, LF, LL, LR, IT, LD, WE):
    """Row r of the outputs: the state (W.z, W.vn, W.an) at time t."""
    for i in range(W.z.shape[0]):
        Z[r, i] = W.z[i]
    for i in range(S.nq):
        V[r, i] = W.vn[i]
        A[r, i] = W.an[i]
    element_state(S, W.z, W.vn, W.cs, W.force, W.length, W.rate)
    for k in range(LF.shape[1]):
        LF[r, k] = W.force[k]
        LL[r, k] = W.length[k]
        LR[r, k] = W.rate[k]
    for k in range(LD.shape[1]):
        LD[r, k] = W.mags[k]
    T[r] = t
    IT[r] = its
    WE[r] = work


@jit_inner
def _local_error(S, z, xn, vn, an, h, t, T, Z, row, smooth, weight):
    """The largest local error [m or rad] of the step of length h from t to the solution z: the
    Zienkiewicz-Xie estimate h^2/12 (a_n+1 - a_n) = h^3/12 x^(3) + O(h^4), with x^(3) from the
    third divided difference of the positions at the step's end and the last three rows when the
    motion has been smooth over them (``smooth`` >= 3 rows since the start, an event or a
    load's jump). The positions hold the constraints exactly and carry none of the period-2
    ripple the trapezoidal rule leaves on the accelerations of a constrained body, which an
    estimate from a_n+1 - a_n would see, and shorten the step for, and so amplify."""
    nq = S.nq
    err = 0.0
    if smooth >= 3:
        t0 = T[row - 2]
        t1 = T[row - 1]
        t2 = T[row]
        t3 = t + h
        for i in range(nq):
            d01 = (Z[row - 1, i] - Z[row - 2, i]) / (t1 - t0)
            d12 = (Z[row, i] - Z[row - 1, i]) / (t2 - t1)
            d23 = (z[i] - Z[row, i]) / (t3 - t2)
            d012 = (d12 - d01) / (t2 - t0)
            d123 = (d23 - d12) / (t3 - t1)
            err = max(err, weight[i] * abs((d123 - d012) / (t3 - t0)))
        return 0.5 * h * h * h * err  # h^3/12 * 6 f[t0, t1, t2, t3]
    c0 = 4.0 / (h * h)
    c1 = 4.0 / h
    for i in range(nq):
        a_new = c0 * (z[i] - xn[i]) - c1 * vn[i] - an[i]
        err = max(err, weight[i] * abs(a_new - an[i]))
    return err * h * h / 12.0


@jit_ir
def _holds_together(S, X):
    """Some pair holds its profiles together (a rigid one, or a closed rigid-unilateral one): only
    then do the trapezoidal rule's multipliers ripple and the steps need :func:`restart`."""
    for k in range(S.ct_law.shape[0]):
        if S.ct_z[k] >= 0 and pair_constrained(S, X, k):
            return True
    return False


@jit_inner
def restart(S, W, zp, vp, h_old, h_new):
    """The state (W.z, W.vn, W.an) made consistent at the start of a step of ``h_new``, after one
    of ``h_old`` from the row (zp, vp).

    The trapezoidal rule holds a rigid pair's profiles together at the position level only: its
    normal velocity carries an offset of its own, (h/2) times the constraint's curvature along
    the motion, which the mean of the rates at a step's two ends measures. At a change of step
    the offset no longer fits, and the difference alternates from step to step and makes the
    accelerations' and multipliers' period-2 ripple grow by 4/h of it each step (measured: 15 N
    per step in rect 180 N, 1,900 N by its -6 deg limit). So the
    velocities of each body held to the femur by a rigid pair (unframed) are set along the
    common normal to the offset scaled to the new step (an M^-1-orthogonal change, a plastic
    impulse, :func:`kneedyn.model.contact.impact_impulse`), and then the accelerations and
    multipliers restart consistent with the equations of motion (:func:`consistent_state`)."""
    z = W.z
    vn = W.vn
    for k in range(S.ct_law.shape[0]):
        if S.ct_framed[k] or S.ct_z[k] < 0 or not pair_constrained(S, W.state, k):
            continue
        rate = pair_gap_rate(S, k, z, vn)[1]
        offset = 0.5 * (rate + pair_gap_rate(S, k, zp, vp)[1]) * (h_new / h_old) if h_old > 0.0 else 0.0
        nx, ny, arm, w = normal_mobility(S, k, z)
        add_normal_impulse(S, k, vn, impact_impulse(0.0, rate - offset, w)[0], nx, ny, arm)
    consistent_state(S, W.state, z, vn, W.mags, W.an, W.dz, W.v, W.acc, W.Q, W.C, W.cs, W.force, W.length, W.rate)


@jit_cold
def _land_on_angle(S, W, zs, t0, h, target, i_angle, rtol, floors, max_iter):
    """The step length s in (0, h] from t0 whose solution has z[i_angle] = target, by the
    Illinois variant of regula falsi (W.z at h has crossed it). Returns (code, s, iterations, info),
    W.z the solution at s."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    lo = 0.0
    flo = W.xn[i_angle] - target
    hi = h
    fhi = W.z[i_angle] - target
    side = 0
    its = 0
    s = h
    for _ in range(60):
        if fhi == 0.0 or hi - lo <= 1e-12 * h:
            break
        s = illinois_point(lo, flo, hi, fhi)
        code, it, info = trial_step(S, W, zs, t0, s, rtol, floors, max_iter, h)
        its += it
        if code != 0:
            return code, s, its, info
        f = W.z[i_angle] - target
        if abs(f) <= 1e-13:
            return 0, s, its, 0.0
        lo, flo, hi, fhi, side = illinois_update(lo, flo, hi, fhi, side, s, f)
    s = hi  # the side at or past the limit: the run stops on it
    code, it, info = trial_step(S, W, zs, t0, s, rtol, floors, max_iter, h)
    return code, s, its + it, info


@jit_lazy(Tuple((int64, float64, float64, int64, int64)))
def _to_first_event(S, W, Z, row, t, hs, rtol, floors, max_iter, consistent):
    """The step of length ``hs`` from row ``row`` (time t), whose solution W.z has just converged,
    shortened to its first contact event if one falls inside it (:func:`first_event`): W.z is then
    the state there (a trial step to it, or at once the row's state W.zs for an event at t, with
    the loads at t). Returns (code, s, info, pair, iterations): s the step's new length, pair -1
    when no event fell inside; a failure's code, with s the time reached and its info."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    zs, z = W.zs, W.z
    for i in range(zs.shape[0]):
        zs[i] = Z[row, i]
    code, s_ev, ev = first_event(S, W, zs, t, hs, rtol, floors, max_iter, hs, consistent)
    if code != 0:
        return code, t + hs, s_ev, -1, 0
    if ev < 0:
        return 0, s_ev, 0.0, ev, 0
    if s_ev > 0.0:
        code, it, info = trial_step(S, W, zs, t, s_ev, rtol, floors, max_iter, hs)
        if code != 0:
            return code, t + s_ev, info, ev, it
        return 0, s_ev, 0.0, ev, it
    for i in range(zs.shape[0]):  # element by element: a slice assignment compiles its shape error's text
        z[i] = zs[i]
    load_magnitudes(S, t, W.mags)
    return 0, s_ev, 0.0, ev, 0


@jit_lazy(Tuple((int64, int64, float64, int64)))
def _event_rows(S, W, ev, row, t, hs, its, work, T, Z, V, A, LF, LL, LR, IT, LD, WE, EV, nev):
    """Pair ``ev``'s event at the end t of an accepted step of length ``hs`` (:func:`apply_event`),
    after a row of the state before the impulse when it is an impact after a step of some length.
    Returns the last row written, the iterations and the external work left for the next row (0
    after that row), and the number of events."""
    S = borrowed(S)  # the caller holds S and W: reads without reference counts
    W = borrowed_work(W)
    if W.state.ct_open[ev] == 1 and hs > 0.0:  # an impact: the row before the impulse
        row += 1
        _write_row(S, W, row, t, its, work, T, Z, V, A, LF, LL, LR, IT, LD, WE)
        its = 0
        work = 0.0
    return row, its, work, apply_event(S, W, ev, t, EV, nev)


#: the compiled functions an adaptive run with contact events calls besides its kernel (each
#: :data:`kneedyn._jit.jit_lazy`)
EVENT_CODE = (_to_first_event, _event_rows, first_event, apply_event)


def _make_adaptive():
    """:func:`adaptive_run`, whose contact events (:func:`kneedyn.solve.newmark.first_event`,
    :func:`kneedyn.solve.newmark.apply_event`) are lazy functions, as
    :func:`kneedyn.solve.newmark._make_run`'s."""

    @jit
    def adaptive_run(S, W, t_end, h0, h_min, h_max, tol, control, weight, i_angle, alpha_stop, stop_turning, turn_tol,
                     unilateral, rtol, atol, max_iter, T, Z, V, A, LF, LL, LR, IT, LD, WE, EV, ST):
        """Integrate from the state W.z at rest (``W``: :func:`kneedyn.solve.newmark.new_work`, held by
        the caller for the whole run) to ``t_end`` [s] with error-controlled steps, the first
        ``h0`` long, none shorter than ``h_min`` (a step that fails there stops the run) nor longer
        than ``h_max``; ``tol``: the local error per step [m, rad].

        The outputs are those of :func:`kneedyn.solve.newmark.newmark_run`, one row per accepted step
        (and two at an impact), with the rows' times in T; WE holds every step's external work.
        ``atol``: the Newton floors at a step of ``h0`` (the multipliers' grow as (h0/h)^2, like the
        inertia term's round-off). ST (6) receives the statistics (:data:`STAT_FIELDS`). Returns
        ``(status, last_row, info, turning_row, number of events)`` (the stops of
        :func:`kneedyn.solve.newmark.check_stops` and :func:`kneedyn.solve.newmark.turning_point`, as
        the fixed steps'); status :data:`FULL` when the rows ran out.
        """
        b = borrowed_array
        S = borrowed(S)
        W = borrowed_work(W)
        atol = b(atol)
        T, Z, V, A, LF, LL, LR, IT, LD, WE, EV, ST = (b(T), b(Z), b(V), b(A), b(LF), b(LL), b(LR), b(IT), b(LD), b(WE),
                                                       b(EV), b(ST))
        z, xn, vn, an, zs = W.z, W.xn, W.vn, W.an, W.zs
        safety, grow_max, shrink_max, keep_low, keep_high, per_unit = (control[0], control[1], control[2], control[3],
                                                                       control[4], control[5] > 0.0)
        n = z.shape[0]
        nq = S.nq
        cap = T.shape[0]
        nev = np.int64(0)  # not literals: as in kneedyn.solve.newmark
        accepted = 0
        rejected = 0
        h_small = np.inf
        h_large = 0.0
        ST[0] = 0.0
        ST[1] = 0.0
        ST[2] = np.nan
        ST[3] = np.nan
        ST[4] = 0.0
        ST[5] = 0.0
        load_magnitudes(S, 0.0, W.mags)
        initial_state(S, W.state, z, W.mags, an, W.dz, W.v, W.acc, W.Q, W.C, W.cs, W.force, W.length, W.rate)
        for i in range(nq):
            xn[i] = z[i]
            vn[i] = 0.0
        _write_row(S, W, np.int64(0), 0.0, np.int64(0), 0.0, T, Z, V, A, LF, LL, LR, IT, LD, WE)
        load_forces(S, xn, W.mags, W.qs, W.cs)  # the loads' generalized force at the step's start
        floors = atol.copy()
        eps = 1e-9 * h0
        jump = next_load_jump(S, 0.0, eps)
        alpha_min = z[i_angle]
        row_min = 0
        turn_row = -1
        row = np.int64(0)
        t = 0.0
        h = h0
        restarted = True  # the algebraic unknowns' history starts afresh (the start, an event)
        order = 2.0 if per_unit else 3.0  # the estimate's power of h
        # rows of smooth motion up to the current one (since the start, an event or a jump); the
        # literals typed as np.int64 (as ``row``, ``nev``): Numba compiles a callee once for each
        # argument type it meets while typing, a literal's first (docs/performance.md, "Session 15")
        smooth = np.int64(1)
        zero_events = 0  # events in a row at one time
        consistent = np.bool_(True)  # not the literal True: the fixed steppers' typing, one compile of the events' code
        while t < t_end - eps:
            if row + 3 >= cap:
                return FULL, row, 0.0, turn_row, nev
            # a step within 10 % of a jump or of the end time is stretched onto it (no sliver after it)
            hs = min(h, h_max)
            reach = min(1.1 * hs, h_max)
            if t_end - t <= reach:
                hs = t_end - t
            land = jump <= t + min(hs, reach) + eps
            if land:
                hs = jump - t
            # the predictor: the coordinates by Taylor, the algebraic unknowns linear in time from the
            # last two rows
            for i in range(nq):
                z[i] = xn[i] + hs * vn[i] + 0.5 * hs * hs * an[i]
            dt_prev = T[row] - T[row - 1] if row > 0 else 0.0
            for i in range(nq, n):
                if restarted or dt_prev <= 0.0:
                    z[i] = Z[row, i]
                else:
                    z[i] = Z[row, i] + (Z[row, i] - Z[row - 1, i]) * (hs / dt_prev)
            if land:
                load_magnitude_limits(S, jump, W.mags, W.right)  # the step ends on the left limits
            else:
                load_magnitudes(S, t + hs, W.mags)
            grow = max(1.0, (h0 / hs) ** 2)
            for i in range(n):
                floors[i] = atol[i] * grow if S.kind[i] == MULTIPLIER else atol[i]
            code, its, info = newton_solve(S, W.state, z, xn, vn, an, hs, W.mags, rtol, floors, max_iter, W.res, W.jac, W.dz,
                                               W.v, W.acc, W.Q, W.C, W.cs, W.force, W.length, W.rate)
            if code != 0:
                if hs > h_min * (1.0 + 1e-9):
                    rejected += 1
                    ST[5] += its
                    h = max(h_min, 0.25 * hs)
                    continue
                ST[4] = t + hs
                return code, row, info, turn_row, nev
            err = _local_error(S, z, xn, vn, an, hs, t, T, Z, row, smooth, weight) / tol
            if per_unit:
                err *= h0 / hs
            if err > 1.0 and hs > h_min * (1.0 + 1e-9):
                rejected += 1
                ST[5] += its
                h = max(h_min, hs * max(shrink_max, safety * err ** (-1.0 / order)))
                continue
            h_ctrl = hs  # the length the error was controlled on
            cut = land  # the step was shortened to a jump, an event or the flexion limit
            # a rigid-unilateral pair's lift-off or impact ends the step where it happens
            ev = -1
            if S.has_unilateral:  # the contact events (lazy: compiled at the first call)
                code, s_ev, info, ev, it = _to_first_event(S, W, Z, row, t, hs, rtol, floors, max_iter, consistent)
                its += it
                if code != 0:
                    ST[4] = s_ev
                    return code, row, info, turn_row, nev
                if ev >= 0:
                    land = False
                    cut = True
                    hs = s_ev
            stop = False
            if ev < 0 and z[i_angle] <= alpha_stop:  # land on the flexion limit
                for i in range(n):
                    zs[i] = Z[row, i]
                code, hs, it, info = _land_on_angle(S, W, zs, t, hs, alpha_stop, i_angle, rtol, floors, max_iter)
                its += it
                if code != 0:
                    ST[4] = t + hs
                    return code, row, info, turn_row, nev
                land = False
                cut = True
                stop = True
            if ev >= 0 and hs == 0.0:
                zero_events += 1
                if zero_events > EVENTS_PER_STEP:
                    ST[4] = t
                    return CHATTER, row, 0.0, turn_row, nev
            else:
                zero_events = 0
            # accept the step of length hs
            if hs > 0.0:
                work = step_work(S, W.qs, W.qe, W.mags, xn, z, W.cs)  # inlined: once per step
                advance_piece(S, W, hs, h_ctrl)
                update_contact_memory(S, W.state, z, vn)
                accepted += 1
                h_small = min(h_small, hs)
                h_large = max(h_large, hs)
            else:
                work = 0.0
            t = jump if land else t + hs
            restarted = False
            if ev >= 0:
                row, its, work, nev = _event_rows(S, W, ev, row, t, hs, its, work, T, Z, V, A, LF, LL, LR, IT, LD, WE, EV,
                                                  nev)
                restarted = True
                smooth = np.int64(0)
                if nev >= EV.shape[0]:
                    ST[4] = t
                    return CHATTER, row, 0.0, turn_row, nev
            if land:  # the loads jump: the motion goes on from accelerations and multipliers consistent with their right limits
                load_magnitude_limits(S, jump, W.left, W.right)
                for k in range(W.left.shape[0]):
                    W.mags[k] = W.right[k]
                    W.right[k] -= W.left[k]
                load_forces(S, z, W.right, W.qj, W.cs)
                for i in range(nq):
                    W.qs[i] += W.qj[i]
                restart(S, W, Z[row], V[row], hs, min(h, h_max))
                jump = next_load_jump(S, jump, eps)
                restarted = True
                smooth = np.int64(0)
            code, info = check_stops(S, z, unilateral)
            if code != 0:
                ST[4] = t
                return code, row, info, turn_row, nev
            # the next step's length
            fac = grow_max if err <= 0.0 else min(grow_max, safety * err ** (-1.0 / order))
            h_next = h
            if cut:  # a shortened step says nothing about a longer one
                if fac < keep_low:
                    h_next = min(h, h_ctrl * fac)
            elif fac < keep_low or fac > keep_high:
                h_next = h_ctrl * fac
            h_next = min(max(h_next, h_min), h_max)
            if not restarted and _holds_together(S, W.state):  # every step starts consistent (an event and a jump have restarted already)
                restart(S, W, Z[row], V[row], hs, h_next)
            h = h_next
            row += 1
            _write_row(S, W, row, t, its, work, T, Z, V, A, LF, LL, LR, IT, LD, WE)
            smooth += 1
            ST[0] = accepted
            ST[1] = rejected
            ST[2] = h_small
            ST[3] = h_large
            ST[4] = t
            if turn_row < 0:
                alpha_min, row_min, turn_row = turning_point(z[i_angle], Z[0, i_angle], alpha_min, row_min, row, turn_tol)
                if turn_row >= 0 and stop_turning:
                    return TURN, turn_row, 0.0, turn_row, nev
            if stop:
                return FLEX, row, 0.0, turn_row, nev
        return END, row, 0.0, turn_row, nev

    return adaptive_run


#: the adaptive stepper (the contact events of a rigid-unilateral pair compiled when such a run first calls them)
adaptive_run = _make_adaptive()



@jit
def resample(S, T, Z, V, A, t_out, Zo, Vo, Ao, LFo, LLo, LRo, LDo):
    """The outputs at the times ``t_out`` (ascending, within T) from the rows (T, Z, V, A) of an
    adaptive run: the coordinates by the cubic Hermite interpolant of their values and
    velocities at the ends of each step (for the average-acceleration rule, whose steps satisfy
    x_n+1 - x_n = h (v_n + v_n+1) / 2, it is the method's own quadratic with the step's mean
    acceleration), the velocities by its derivative, the accelerations and the algebraic unknowns
    linearly; the force elements' state and the loads at the interpolated state and time. At an
    event's time (two rows) the row after it is taken."""
    S = borrowed(S)  # the caller holds S
    n = Z.shape[1]
    nq = S.nq
    nf = LFo.shape[1]
    cs = np.zeros((nq // 3, 2))
    force = np.zeros(nf)
    length = np.zeros(nf)
    rate = np.zeros(nf)
    mags = np.zeros(LDo.shape[1])
    q = np.zeros(nq)
    v = np.zeros(nq)
    k = 0
    last = T.shape[0] - 1
    for j in range(t_out.shape[0]):
        t = t_out[j]
        while k < last - 1 and T[k + 1] <= t:
            k += 1
        h = T[k + 1] - T[k]
        if h <= 0.0 or t >= T[k + 1]:  # on an event's pair of rows, or at the end: the later row
            r = k + 1
            for i in range(n):
                Zo[j, i] = Z[r, i]
            for i in range(nq):
                Vo[j, i] = V[r, i]
                Ao[j, i] = A[r, i]
        else:
            s = (t - T[k]) / h
            h00 = (1.0 + 2.0 * s) * (1.0 - s) * (1.0 - s)
            h10 = s * (1.0 - s) * (1.0 - s)
            h01 = s * s * (3.0 - 2.0 * s)
            h11 = s * s * (s - 1.0)
            d00 = 6.0 * s * (s - 1.0) / h
            d10 = (1.0 - s) * (1.0 - 3.0 * s)
            d11 = s * (3.0 * s - 2.0)
            for i in range(nq):
                Zo[j, i] = h00 * Z[k, i] + h10 * h * V[k, i] + h01 * Z[k + 1, i] + h11 * h * V[k + 1, i]
                Vo[j, i] = d00 * (Z[k, i] - Z[k + 1, i]) + d10 * V[k, i] + d11 * V[k + 1, i]
                Ao[j, i] = (1.0 - s) * A[k, i] + s * A[k + 1, i]
            for i in range(nq, n):
                Zo[j, i] = (1.0 - s) * Z[k, i] + s * Z[k + 1, i]
        for i in range(nq):
            q[i] = Zo[j, i]
            v[i] = Vo[j, i]
        element_state(S, q, v, cs, force, length, rate)
        for m in range(nf):
            LFo[j, m] = force[m]
            LLo[j, m] = length[m]
            LRo[j, m] = rate[m]
        load_magnitudes(S, t, mags)
        for m in range(mags.shape[0]):
            LDo[j, m] = mags[m]
