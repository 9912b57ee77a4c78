"""Two kernels that call one function only compiled code calls (tests/unit/test_jit_cache.py:
its library emits no machine code, and a second process links the cached copy)."""

from __future__ import annotations

from kneedyn._jit import jit, jit_inner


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
