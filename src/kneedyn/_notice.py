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
    and no index in its cache directory (deleted by the guard, or never written)."""
    if dispatcher.overloads:
        return False
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return index is None or not os.path.isfile(index)


#: the environment variable that turns the compile announcement on: the ``kneedyn`` command sets
#: it (the Python API stays quiet unless it is set)
ANNOUNCE_ENV = "KNEEDYN_COMPILE_NOTICE"

#: the first compile of each kernel from an empty cache on a 2-core machine like the project's, for
#: the announcement [s]. From ``make bench`` (session 13, docs/performance.md): the fixed stepper
#: 41.5 s; then the adaptive kernels 29 s more, the contact events' kernels 76 s more (fixed and
#: adaptive together), the batch kernel 7 s more, each reusing what the ones before had compiled;
#: a kernel that is the first of its process compiles those shared pieces itself (about 35 s).
#: Session 14 made the fixed stepper's 0.81 of that (57.1 s against 70.5 s on a day the machine
#: ran 1.6 times slower: about 34 s at session 13's speed) and left the others within the noise.
#: Session 15 compiled each function once (no second typing for a literal argument): the contact
#: events' kernels 87.1 s against 109.8 s in a profile, 0.63 of the baseline in make bench, so
#: the estimates with contact events are 0.8 of what they were
COMPILE_ESTIMATE_S = {"fixed": 40, "fixed, with contact events": 75, "adaptive": 70,
                      "adaptive, with contact events": 100, "batch": 50, "batch, with contact events": 80,
                      "fixed, generalized-alpha": 55, "fixed, with contact events, generalized-alpha": 85}


_announced: set[str] = set()


class compile_notice:
    """Around a kernel's first call: when :data:`ANNOUNCE_ENV` is "1" and the call will compile
    (:func:`needs_compile`), one line on stderr with the expected time, and a spinner while it
    runs (on a terminal). Nothing when the cache is warm."""

    def __init__(self, dispatcher, kind: str):
        self.active = (os.environ.get(ANNOUNCE_ENV) == "1" and kind not in _announced and needs_compile(dispatcher))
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
