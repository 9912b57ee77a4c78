"""The one Numba decorator kneedyn compiles its physics with, and a guard for its cache.

``cache=True`` keeps compiled code between processes; ``error_model="numpy"`` lets a division
by zero give inf/nan (caught by the solvers' finiteness checks) instead of raising, which keeps
the hot loop free of Python exception checks. No ``fastmath``: results stay bit-reproducible.
``nogil=True``: the compiled solvers release the GIL, so a sweep's runs execute in parallel on
the threads of one process (a threaded Dask worker) as well as on worker processes.

Numba checks a cached function against its own source file only, while the kernel inlines
functions from several files: after an edit to, say, the ligament law, the stepper's cached
machine code would still hold the old law. The guard below hashes every source file of the
package and clears the package's Numba cache when the hash changes.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from numba import njit

_PKG = Path(__file__).resolve().parent


def _source_hash() -> str:
    h = hashlib.sha256()
    for p in sorted(_PKG.rglob("*.py")):
        h.update(p.relative_to(_PKG).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _guard_cache() -> None:
    stamp = _PKG / "__pycache__" / "kneedyn-numba.stamp"
    digest = _source_hash()
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return
        for f in _PKG.rglob("__pycache__/*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{id(stamp)}.tmp")
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:  # a read-only installation is never edited; Numba's own cache applies
        pass


_guard_cache()

jit = njit(cache=True, error_model="numpy", nogil=True)

#: for the functions only compiled code calls: no CPython or C wrapper (a System's wrapper alone
#: took seconds to compile), and LLVM's ``alwaysinline`` (``forceinline``): LLVM inlines each
#: into its compiled callers, as fast as Numba's IR-level inlining made the hot loop, without
#: its cost (Numba copied the IR and reran its passes at every call site)
jit_inner = njit(cache=True, error_model="numpy", nogil=True, forceinline=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)

#: for the smallest helpers (a few lines, or glue that only loops over calls): inlined at Numba's
#: IR level, so they compile no library of their own (each library costs its LLVM optimization
#: and machine code, whole subtree included, however small the function). Numba copies the IR at
#: every call site, so only small functions belong here
jit_ir = njit(cache=True, error_model="numpy", nogil=True, inline="always")

#: :data:`jit_inner` with a CPython wrapper, for the few helpers tests and studies also call
jit_inner_py = njit(cache=True, error_model="numpy", nogil=True, forceinline=True)
