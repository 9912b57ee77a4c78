"""Many runs of one model structure in one compiled call: what a sweep's chunk executes.

Each run is the fixed-step stepper :func:`~kneedyn.solve.newmark.newmark_run`, unchanged, on its
own element tables; the batch only keeps one set of row arrays for all its runs and reduces each
run to its scalar outputs (:func:`~kneedyn.solve.summary.summary_vector`) before the next one
overwrites them. The values are those of one :func:`kneedyn.simulate.integrate` per run, bit for
bit. What a chunk saves: the Python around every run (the raw run, its summary, the row arrays'
allocation), and on a threaded worker the wait for the GIL after every run's compiled call; the
whole chunk's integration holds no GIL.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit
from ..model.assembly import system_row
from .newmark import new_work, newmark_run
from .summary import summary_vector

#: a run's slots in the batch's output before its :func:`~kneedyn.solve.summary.summary_vector`
HEAD = ("status", "last_row", "fail_step", "info", "turning_row", "events", "turning_time", "turning_flexion")
_H = len(HEAD)


def batch_stepper(B):
    """The batch kernel: :func:`newmark_batch` (whose stepper compiles the contact events' code,
    :data:`kneedyn.solve.newmark.EVENT_CODE`, when a batch's runs first need it)."""
    return newmark_batch


@jit
def newmark_batch(B, Z0, ATOL, dt, nsteps, i_angle, alpha_stop, stop_turning, turn_tol, unilateral, rtol, max_iter,
                  TIME, FLEX, Z, V, A, LF, LL, LR, IT, LD, WE, EV, OUT):
    """Run every system ``r`` of the batch ``B`` (:func:`~kneedyn.model.assembly.stack_systems`)
    from the state ``Z0[r]`` with the Newton floors ``ATOL[r]``; row ``r`` of ``OUT`` receives
    :data:`HEAD`, then the run's summary vector.

    ``TIME`` (nsteps + 1, 1) holds the grid's times k dt; ``FLEX`` (nsteps + 1, 1) is work
    space for the flexion [deg]; Z ... EV are the row arrays of :func:`newmark_run`, reused by
    every run (only the rows a run computes are read).
    """
    for r in range(Z0.shape[0]):
        S = system_row(B, r)
        W = new_work(S, Z0[r], LF.shape[1], LD.shape[1])  # held here for the run (the stepper borrows it)
        code, last, fail, info, turn_row, nev = newmark_run(
            S, W, dt, nsteps, i_angle, alpha_stop, stop_turning, turn_tol, unilateral, rtol, ATOL[r], max_iter,
            Z, V, A, LF, LL, LR, IT, LD, WE, EV)
        rows = last + 1
        for k in range(rows):
            FLEX[k, 0] = np.degrees(Z[k, i_angle]) - 180.0
        o = OUT[r]
        o[0] = code
        o[1] = last
        o[2] = fail
        o[3] = info
        o[4] = turn_row
        o[5] = nev
        o[6] = TIME[turn_row, 0] if turn_row >= 0 else np.nan
        o[7] = FLEX[turn_row, 0] if turn_row >= 0 else np.nan
        # the summary's contact force: the first pair's N (RawRun.nforce; integrate_batch checks it has one)
        summary_vector(TIME, FLEX, Z, S.ct_z[0], LF, rows, o[_H:])
