"""Time the first compile of the kernels with an empty Numba cache; print JSON.

Runs a child process with ``NUMBA_CACHE_DIR`` set to a fresh temporary directory (the package's
own cache is left alone), which imports kneedyn, runs the paper case's first fixed-step
``simulate`` and then, with ``--all``, the error-controlled kernels of ``benchmarks/kernel.py``.
With ``--sites`` the child also counts Numba's IR-level inlining: for each function inlined
(``inline="always"``), its call sites and the seconds spent inlining it, its own inlining included
(Numba copies a function's IR and reruns its untyped passes at every site, so the count of
sites of a large function sets much of the compile time).

    python benchmarks/compile_time.py [--all] [--sites]

Takes 3-7 minutes on this machine. Not part of ``make bench``; docs/performance.md quotes it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def _count_inlining() -> dict:
    """Wrap Numba's inliner (in this child process only) to count sites and time per callee."""
    from numba.core import inline_closurecall

    stats: dict = {}
    original = inline_closurecall.InlineWorker.inline_function

    def counted(self, caller_ir, block, i, function, arg_typs=None):
        t = time.perf_counter()
        try:
            return original(self, caller_ir, block, i, function, arg_typs)
        finally:
            entry = stats.setdefault(getattr(function, "__qualname__", str(function)), [0, 0.0])
            entry[0] += 1
            entry[1] += time.perf_counter() - t

    inline_closurecall.InlineWorker.inline_function = counted
    return stats


def child(all_kernels: bool, sites: bool) -> dict:
    stats = _count_inlining() if sites else {}
    t = time.perf_counter()
    import kneedyn
    from kneedyn.simulate import SolverSettings, integrate

    out = {"version": kneedyn.__version__, "file": kneedyn.__file__, "import_s": time.perf_counter() - t}
    t = time.perf_counter()
    kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.5)
    out["first_fixed_simulate_s"] = time.perf_counter() - t
    if all_kernels:
        t = time.perf_counter()
        settings = SolverSettings(t_end=0.6, stop_at_turning_point=True, adaptive=True)
        for preset, amplitude in (("moeinzadeh1983", 60.0), ("moeinzadeh1983-compliant", 180.0)):
            integrate(kneedyn.load_preset(preset), kneedyn.RectangularPulse(amplitude, 0.05), settings=settings)
        out["then_adaptive_s"] = time.perf_counter() - t
    if sites:
        ranked = sorted(stats.items(), key=lambda kv: -kv[1][1])
        out["inlined"] = [{"function": k, "sites": n, "seconds_incl": round(s, 1)} for k, (n, s) in ranked[:20]]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--all", action="store_true", help="also the error-controlled kernels")
    ap.add_argument("--sites", action="store_true", help="count and time Numba's inlining per function")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.all, args.sites)))
        return
    with tempfile.TemporaryDirectory(prefix="kneedyn-numba-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, __file__, "--child"] + (["--all"] if args.all else []) + (["--sites"] if args.sites else [])
        t = time.perf_counter()
        done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
        out = json.loads(done.stdout.strip().splitlines()[-1])
        out["process_s"] = time.perf_counter() - t
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
