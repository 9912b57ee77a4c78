"""A run's scalar outputs (peaks, their times, extremes), computed in compiled code.

One implementation for every caller: :func:`kneedyn.solve.result.summarize` (a result table, a
raw run) and the batch stepper (:mod:`kneedyn.solve.batch`), which summarizes each run of a
sweep's chunk in the same compiled call that integrates it. The reductions keep NumPy's
semantics, so the values are the ones ``argmax`` and ``min`` gave: the first maximum, and a NaN
wins (a NaN in a column is its peak and its least value).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit, jit_inner, jit_ir

#: the slots of :func:`summary_vector` after the force elements' (peak, its time) pairs
TAIL = ("peak_N", "t_peak_N", "min_N", "end_time", "end_flexion", "min_flexion")


def summary_width(n_force: int) -> int:
    """The length of :func:`summary_vector`'s output for ``n_force`` force elements."""
    return 2 * n_force + len(TAIL)


@jit_inner
def peak_row(x, rows, col):
    """The row of the largest ``x[:rows, col]``, as ``argmax``: the first maximum, or the first NaN."""
    best = 0
    v = x[0, col]
    if math.isnan(v):
        return 0
    for k in range(1, rows):
        u = x[k, col]
        if math.isnan(u):
            return k
        if u > v:
            v = u
            best = k
    return best


@jit_ir
def least(x, rows, col):
    """``x[:rows, col].min()``: NaN if the column holds one."""
    v = x[0, col]
    for k in range(1, rows):
        u = x[k, col]
        if math.isnan(u):
            return u
        if u < v:
            v = u
    return v


@jit
def summary_vector(time, flexion, N, i_n, LF, rows, out):
    """The scalar outputs of the first ``rows`` rows into ``out`` (:func:`summary_width` long).

    ``time`` [s] and ``flexion`` [deg] are (rows, 1) columns, ``N[:, i_n]`` the contact force [N]
    (a column of the unknowns, or a (rows, 1) column), ``LF`` (rows, n_force) the tensions [N]:
    ``out`` holds each force element's peak and its time, then :data:`TAIL`.
    """
    nf = LF.shape[1]
    for k in range(nf):
        r = peak_row(LF, rows, k)
        out[2 * k] = LF[r, k]
        out[2 * k + 1] = time[r, 0]
    j = 2 * nf
    r = peak_row(N, rows, i_n)
    out[j] = N[r, i_n]
    out[j + 1] = time[r, 0]
    out[j + 2] = least(N, rows, i_n)
    out[j + 3] = time[rows - 1, 0]
    out[j + 4] = flexion[rows - 1, 0]
    out[j + 5] = least(flexion, rows, 0)


def column(x: np.ndarray) -> np.ndarray:
    """A 1-D array as the (rows, 1) column :func:`summary_vector` takes (a view when it can be)."""
    return np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 1)
