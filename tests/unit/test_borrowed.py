"""Borrowed arrays between kneedyn's compiled functions (kneedyn._jit.BorrowedArray, _Dispatcher).

A call from compiled code compiles the callee once, for its arguments' borrowed types, however
the caller holds its arrays; the callee's code counts no references of them; nothing leaks or
is freed twice over a whole run; and a borrowing function may not return a borrowed argument.
"""

from __future__ import annotations

import gc
import math
import re
from typing import NamedTuple

import numba
import numpy as np
import pytest
from numba.core import errors

import kneedyn
from kneedyn._jit import BorrowedArray, BorrowedTuple, jit, jit_inner
from kneedyn.model.assembly import borrowed_array


class _Pair(NamedTuple):
    n: int
    a: np.ndarray
    b: np.ndarray


@jit_inner
def _weighted(p, x, k):
    """sum_i a_i x_i k + sum(x[1:]) + sum(b): reads, a view and a copy of its arguments."""
    s = 0.0
    for i in range(p.a.shape[0]):
        s += p.a[i] * x[i] * k
    y = x[1:]
    return s + y.sum() + p.b.copy().sum()


@jit_inner
def _reads(p, x):
    """sum_i a_i x_i: reads its arguments, makes nothing."""
    s = 0.0
    for i in range(p.a.shape[0]):
        s += p.a[i] * x[i]
    return s


@jit
def _four_calls(p, x):
    """_weighted with x owned, a new array, a view, and everything borrowed; a literal k each
    time, once by keyword; and _reads."""
    return (_weighted(p, x, 2) + _weighted(p, np.ones(3), 1) + _weighted(p, x[:], k=1)
            + _weighted(_Pair(p.n, borrowed_array(p.a), borrowed_array(p.b)), borrowed_array(x), 3) + _reads(p, x))


def _weighted_py(p, x, k):
    return float(np.dot(p.a, x) * k + x[1:].sum() + p.b.sum())


def _compiled(p, x) -> float:
    """_four_calls(p, x), compiled in this process (not loaded from the cache), so that the
    callee's dispatcher holds what the typing of the calls asked of it."""
    got = _four_calls(p, x)
    _four_calls.recompile()  # compiles afresh: the callee is typed for each call again
    assert _four_calls(p, x) == got
    return got


def test_a_callee_compiles_once_however_its_callers_hold_their_arrays():
    p, x = _Pair(3, np.arange(3.0), np.ones(2)), np.array([0.5, -1.0, 2.0])
    got = _compiled(p, x)
    want = (_weighted_py(p, x, 2) + _weighted_py(p, np.ones(3), 1) + _weighted_py(p, x, 1) + _weighted_py(p, x, 3)
            + float(np.dot(p.a, x)))
    assert math.isclose(got, want, rel_tol=1e-15)
    assert len(_weighted.overloads) == 1  # an owned, a new, a viewed and a borrowed x; a literal k
    (sig,) = _weighted.overloads
    assert isinstance(sig[0].types[1], BorrowedArray) and isinstance(sig[1], BorrowedArray)
    assert sig[2] == numba.types.int64


def _counts(dispatcher, sig) -> int:
    """NRT reference-count calls in the LLVM IR of ``dispatcher``'s own function for ``sig``."""
    ir = dispatcher.inspect_llvm(sig)
    name = dispatcher.overloads[sig].fndesc.mangled_name
    body = re.search(r'define [^\n]*@"?' + re.escape(name) + r'"?\(.*?\n}\n', ir, re.S).group(0)
    return len(re.findall(r"call void @NRT_(?:incref|decref)", body))


def test_a_borrowing_callee_counts_no_references_where_a_plain_one_does():
    p, x = _Pair(3, np.arange(3.0), np.ones(2)), np.array([0.5, -1.0, 2.0])
    _compiled(p, x)
    _weighted.recompile()  # its code, not the cache's (which Numba does not let one inspect)
    (sig,) = _weighted.overloads
    plain = numba.njit(_weighted.py_func)  # the same function, Numba's own dispatcher: plain arrays
    plain(p, x, 2)
    (plain_sig,) = plain.overloads
    assert _counts(plain, plain_sig) > 0  # the control: Numba counts a plain array's references
    # the borrowed one counts only the view and the copy it makes (plain arrays of its own)
    assert _counts(_weighted, sig) < _counts(plain, plain_sig)
    assert "borrowed array" in str(sig[1])
    _reads.recompile()
    (reads_sig,) = _reads.overloads
    assert _counts(_reads, reads_sig) == 0  # it makes no array: nothing to count


def _parameters(dispatcher, sig) -> int:
    """The LLVM parameters of ``dispatcher``'s compiled function for ``sig``."""
    from numba.core.registry import cpu_target

    fndesc = dispatcher.overloads[sig].fndesc
    return len(cpu_target.target_context.call_conv.get_function_type(fndesc.restype, fndesc.argtypes).args)


def test_a_borrowed_table_is_passed_as_one_pointer():
    """The borrowing callee takes its tuple and its array as one pointer each (BorrowedTuple,
    _PassedByPointer), where Numba passes a structure as its fields, one parameter each: the
    tuple's integer and two arrays' 7 fields each, then the array's 7."""
    p, x = _Pair(3, np.arange(3.0), np.ones(2)), np.array([0.5, -1.0, 2.0])
    _compiled(p, x)
    (sig,) = _reads.overloads
    assert isinstance(sig[0], BorrowedTuple) and isinstance(sig[0].types[1], BorrowedArray)
    plain = numba.njit(_reads.py_func)  # the control: Numba's own dispatcher, plain types
    plain(p, x)
    (plain_sig,) = plain.overloads
    # Numba's calling convention: the return slot and the exception slot, then the arguments
    assert _parameters(plain, plain_sig) == 2 + (1 + 7 + 7) + 7
    assert _parameters(_reads, sig) == 2 + 1 + 1


@jit_inner
def _gives_back(x):
    return x


@jit
def _calls_gives_back(x):
    return _gives_back(x).sum()


@jit_inner
def _passes_on(x):
    return _gives_back(x).sum()  # x is borrowed here already: the call's types are the callee's


@jit
def _calls_passes_on(x):
    return _passes_on(x)


@jit_inner
def _maybe_gives_back(x, c):
    return x if c else None


@jit
def _calls_maybe_gives_back(x, c):
    y = _maybe_gives_back(x, c)
    return 0.0 if y is None else y.sum()


@pytest.mark.parametrize("caller", [_calls_gives_back, _calls_passes_on])
def test_a_borrowing_function_may_not_return_a_borrowed_argument(caller):
    with pytest.raises(errors.TypingError, match="returns a borrowed array"):
        caller(np.ones(3))


def test_nor_one_that_may_be_none():
    with pytest.raises(errors.TypingError, match="returns a borrowed array"):
        _calls_maybe_gives_back(np.ones(3), True)


def _stats():
    from numba.core.runtime import rtsys

    s = rtsys.get_allocation_stats()
    return s.alloc, s.free, s.mi_alloc, s.mi_free


def test_a_run_frees_everything_it_allocates_and_nothing_twice():
    """Numba's allocation statistics over whole runs (fixed steps and error-controlled, the
    paper knee and the rigid-unilateral one): every allocation and memory-info made is freed once
    the results are dropped, and a second run of each gives the first's outputs bit for bit. A
    borrowed array wrongly counted would show as a leak (an allocation never freed) or, freed
    too early, as memory reused under a run: outputs that differ, or a crash."""
    from numba.core.runtime import _nrt_python  # statistics on for this process (NUMBA_NRT_STATS at start-up)

    from kneedyn.simulate import SolverSettings, integrate

    paper, unilateral = kneedyn.load_preset("moeinzadeh1983"), kneedyn.load_preset("moeinzadeh1983-unilateral")
    pulse = kneedyn.RectangularPulse(180.0, 0.05)
    runs = [(paper, SolverSettings(t_end=0.05)), (paper, SolverSettings(t_end=0.05, adaptive=True)),
            (unilateral, SolverSettings(t_end=0.05))]
    first = [integrate(model, pulse, settings=settings) for model, settings in runs]  # compiled before the count
    _nrt_python.memsys_enable_stats()
    gc.collect()
    before = _stats()
    for (model, settings), was in zip(runs, first):
        result = integrate(model, pulse, settings=settings)
        assert result.status == was.status and result.rows == was.rows > 1
        for name in ("Z", "V", "LF"):
            assert np.array_equal(getattr(result, name), getattr(was, name))
        del result
    gc.collect()
    alloc, free, mi_alloc, mi_free = (b - a for a, b in zip(before, _stats()))
    assert alloc > 0 and mi_alloc > 0  # the count ran
    assert (alloc, mi_alloc) == (free, mi_free)
