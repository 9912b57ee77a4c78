"""The announcement of a first compile: one line on stderr with the time to expect, and a spinner.

Kept apart from :mod:`kneedyn._jit`, which every module with compiled code imports: an edit
here (the estimates below, after a ``make bench``) discards no compiled kernel
(:func:`kneedyn._jit._guard` digests a compiled module's imports).
"""

from __future__ import annotations

import os
import threading


def needs_compile(dispatcher) -> bool:
    """True when calling ``dispatcher`` will compile it: it has no machine code in this process
    and no index in its cache directory (deleted by the guard, or never written). A lazy
    function (:data:`kneedyn._jit.jit_lazy`) is asked about its compiled function."""
    dispatcher = getattr(dispatcher, "dispatcher", dispatcher)
    if dispatcher.overloads:
        return False
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return index is None or not os.path.isfile(index)


#: the environment variable that turns the compile announcement on: the ``kneedyn`` command sets
#: it (the Python API stays quiet unless it is set)
ANNOUNCE_ENV = "KNEEDYN_COMPILE_NOTICE"

#: the first compile of each kernel from an empty cache on a 2-core machine like the project's, for
#: the announcement [s]. From session 19's ``make bench`` (docs/performance.md), on a fast day: the
#: fixed stepper 20.0 s; then the adaptive kernel 9.9 s more, the contact events' code 5.6 s more
#: (lazy functions that both steppers call, compiled when a run first calls them), the batch
#: kernel 3.7 s more, each reusing what the ones before had compiled; a kernel that is the first
#: of its process compiles those shared pieces itself (about 13.5 s of the fixed stepper's). The
#: machine's speed drifts by about 1.5 to 2 from day to day (session 18's benches: 22.6 to 34.4 s
#: for the fixed stepper), so each estimate is 1.5 times the fast day's: fixed 20; with contact
#: events 20 + 5.6; adaptive 13.5 + 9.9; adaptive with events 13.5 + 9.9 + 5.6; batch 20 + 3.7,
#: with events 20 + 3.7 + 5.6; the generalized-alpha stepper as the paper's rule's times 1.3
#: (its share in session 13), with events plus 5.6
COMPILE_ESTIMATE_S = {"fixed": 30, "fixed, with contact events": 40, "adaptive": 35,
                      "adaptive, with contact events": 45, "batch": 35, "batch, with contact events": 45,
                      "fixed, generalized-alpha": 40, "fixed, with contact events, generalized-alpha": 50}

#: the contact events' code alone, for a kernel already cached (1.5 times 5.6 s)
LAZY_ESTIMATE_S = 10


_announced: set[str] = set()


class compile_notice:
    """Around a kernel's first call: when :data:`ANNOUNCE_ENV` is "1" and the call will compile
    (:func:`needs_compile` of the kernel or of a lazy function in ``lazy``, which the run compiles),
    one line on stderr with the expected time, and a spinner while it runs (on a terminal).
    Nothing when the cache is warm."""

    def __init__(self, dispatcher, kind: str, lazy=()):
        self.active = False
        self.seconds = COMPILE_ESTIMATE_S.get(kind, 60)
        if os.environ.get(ANNOUNCE_ENV) == "1" and kind not in _announced:
            if needs_compile(dispatcher):
                self.active = True
            elif any(needs_compile(d) for d in lazy):  # the kernel is cached: its lazy code alone
                self.active, self.seconds = True, LAZY_ESTIMATE_S
        if self.active:  # once per kernel and process (a sweep's worker threads compile one kernel)
            _announced.add(kind)
        self.kind = kind
        self.status = None

    def __enter__(self):
        if not self.active:
            return self
        from rich.console import Console

        console = Console(stderr=True, highlight=False, soft_wrap=True)
        console.print(f"compiling the {self.kind} solver for this machine, once: about {self.seconds} s "
                      f"(later runs load it from the cache)")
        if console.is_terminal and threading.current_thread() is threading.main_thread():
            self.status = console.status("compiling ...", spinner="dots")
            self.status.__enter__()
        return self

    def __exit__(self, *exc):
        if self.status is not None:
            self.status.__exit__(*exc)
        return False
