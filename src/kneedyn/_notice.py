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
#: the announcement [s]. From session 18's ``make bench`` of aa57df4 (docs/performance.md), on a
#: fast day: the fixed stepper 23.9 s; then the adaptive kernels 12.1 s more, the contact events'
#: kernels 25.2 s more (fixed and adaptive together), the batch kernel 3.9 s more, each reusing
#: what the ones before had compiled; a kernel that is the first of its process compiles those
#: shared pieces itself (about 16 s of the fixed stepper's). The machine's speed drifts by about
#: 1.5 to 2 from day to day (the same session's last bench, in a slow hour: 34.4 s for the fixed
#: stepper), so each estimate is 1.5 times the fast day's: fixed 23.9; with contact events 16 + 14
#: (the fixed part of the events' 25 s); adaptive 16 + 12; adaptive with events 16 + 12 + 14;
#: batch 16 + 7 + 3.9, with events 30 + 3.9; the generalized-alpha steppers as the paper's rule's
#: plus their share in session 13 (1.3 and 1.1 times)
COMPILE_ESTIMATE_S = {"fixed": 35, "fixed, with contact events": 45, "adaptive": 40,
                      "adaptive, with contact events": 60, "batch": 40, "batch, with contact events": 50,
                      "fixed, generalized-alpha": 45, "fixed, with contact events, generalized-alpha": 50}


_announced: set[str] = set()


class compile_notice:
    """Around a kernel's first call: when :data:`ANNOUNCE_ENV` is "1" and the call will compile
    (:func:`needs_compile` of the kernel or of a lazy function in ``lazy``, which the run binds),
    one line on stderr with the expected time, and a spinner while it runs (on a terminal).
    Nothing when the cache is warm."""

    def __init__(self, dispatcher, kind: str, lazy=()):
        self.active = (os.environ.get(ANNOUNCE_ENV) == "1" and kind not in _announced
                       and any(needs_compile(d) for d in (dispatcher, *lazy)))
        if self.active:  # once per kernel and process (a sweep's worker threads compile one kernel)
            _announced.add(kind)
        self.kind = kind
        self.status = None

    def __enter__(self):
        if not self.active:
            return self
        from rich.console import Console

        console = Console(stderr=True, highlight=False, soft_wrap=True)
        seconds = COMPILE_ESTIMATE_S.get(self.kind, 60)
        console.print(f"compiling the {self.kind} solver for this machine, once: about {seconds} s "
                      f"(later runs load it from the cache)")
        if console.is_terminal and threading.current_thread() is threading.main_thread():
            self.status = console.status("compiling ...", spinner="dots")
            self.status.__enter__()
        return self

    def __exit__(self, *exc):
        if self.status is not None:
            self.status.__exit__(*exc)
        return False
