"""Kernels for tests/unit/test_jit_cache.py: two that call one function only compiled code calls
(its library emits no machine code, and a second process links the cached copy), and a third that
calls one of them (a process that loads that one from the cache parses its IR only to link it), and
one that calls a cold function (its machine code its own, called by its symbol), and one that calls
a lazy function (compiled only when bound, called through a slot) in a branch."""

from __future__ import annotations

from numba.core.types import float64, int64

from kneedyn._jit import jit, jit_cold, jit_inner, jit_lazy


@jit_inner
def weighted_sum(x, w):
    s = 0.0
    for i in range(x.shape[0]):
        s += w * x[i] * x[i]
    return s


@jit
def first_kernel(x):
    return weighted_sum(x, 2.0) + 1.0


@jit
def second_kernel(x):
    return 3.0 * weighted_sum(x, 0.5)


@jit
def third_kernel(x):
    return 2.0 * first_kernel(x)  # links first_kernel's library (a wrapper's: Python calls it too)


@jit_cold
def cold_sum(x, w):
    s = 0.0
    for i in range(x.shape[0]):
        s += w * x[i]
    return s


@jit
def cold_kernel(x):
    return cold_sum(x, 2.0) - 1.0  # calls cold_sum's own machine code by its symbol


@jit_lazy(float64)
def lazy_cubes(x, w):
    s = 0.0
    for i in range(x.shape[0]):
        s += w * x[i] * x[i] * x[i]
    return s


@jit
def lazy_kernel(x, use):
    if use:  # the first call of this branch compiles lazy_cubes
        return lazy_cubes(x, 3.0) + 2.0
    return 2.0


@jit_lazy(int64)  # a wrong declaration: it returns a float
def misdeclared(x):
    return x[0] * 0.5


@jit
def misdeclared_kernel(x, use):
    if use:
        return misdeclared(x) + 1
    return 0


@jit_inner
def first_plus_length(x):
    return x[0] + x.shape[0]


@jit
def copy_then_inline(x, flag):
    if flag:
        return -1.0
    y = x  # y keeps x's loaded value; Numba clears x's slot at its last use, here
    return first_plus_length(y)


@jit
def reassign_then_inline(x, z, flag):
    if flag:
        return -1.0
    y = x
    x = z  # y is still the first array
    return first_plus_length(y) + 10.0 * first_plus_length(x)


@jit
def loop_then_inline(x, z):
    s = 0.0
    y = x
    for i in range(3):
        s += first_plus_length(y)  # y's slot, stored before the loop and again at each pass's end, holds it here
        y = z
    return s
