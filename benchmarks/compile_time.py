"""Time the first compile of every kernel with an empty Numba cache, then the warm commands; print JSON.

A child process with ``NUMBA_CACHE_DIR`` set to a fresh temporary directory (the package's own
cache is left alone) imports kneedyn and runs, one after the other, each timed on its own:

- ``first_fixed_simulate_s``: the paper case's first fixed-step ``simulate`` (rect 60 N);
- ``then_adaptive_s``: error-controlled runs of the paper and the compliant knee;
- ``then_events_s``: the rigid-unilateral knee, fixed steps and adaptive (the contact events);
- ``then_batch_s``: a sweep chunk's batch kernel (``integrate_batch``) on two paper runs;
- ``every_kernel_s``: their sum;
- ``compiled_specialisations``: the (function, argument types) pairs of kneedyn's compiled, and
  ``compiled_more_than_once`` the functions among them with more than one.

Then, with that cache now warm, the commands as a user types them (medians of ``--repeat``
runs, wall time of the whole process): ``kneedyn --help``, and ``kneedyn run`` of the paper case
(rect 60 N 0.05 s to 0.45 s, written to a CSV file).

Only kneedyn's public API and the command line are used, so the same script times another
installation: ``make bench`` runs it with this checkout's interpreter and then with the
baseline's, one after the other (each compiles alone), and prints them side by side.

    python benchmarks/compile_time.py [--sites] [--repeat 5]

With ``--sites`` the child also counts Numba's IR-level inlining (``inline="always"``): for each
inlined function, its call sites and the seconds spent inlining it, its own inlining included.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUN_ARGS = ["run", "--preset", "moeinzadeh1983", "--pulse", "rect", "--amplitude", "60", "--duration", "0.05",
            "--t-end", "0.45"]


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


def child(sites: bool) -> dict:
    stats = _count_inlining() if sites else {}
    t = time.perf_counter()
    import kneedyn
    from kneedyn.simulate import SolverSettings, integrate, integrate_batch, model_elements, prepare

    out = {"version": kneedyn.__version__, "file": kneedyn.__file__, "import_s": time.perf_counter() - t}
    paper = kneedyn.load_preset("moeinzadeh1983")
    t = time.perf_counter()
    kneedyn.simulate(paper, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.5)
    out["first_fixed_simulate_s"] = time.perf_counter() - t

    t = time.perf_counter()
    adaptive = SolverSettings(t_end=0.6, stop_at_turning_point=True, adaptive=True)
    for preset, amplitude in (("moeinzadeh1983", 60.0), ("moeinzadeh1983-compliant", 180.0)):
        integrate(kneedyn.load_preset(preset), kneedyn.RectangularPulse(amplitude, 0.05), settings=adaptive)
    out["then_adaptive_s"] = time.perf_counter() - t

    t = time.perf_counter()
    unilateral = kneedyn.load_preset("moeinzadeh1983-unilateral")
    for settings in (SolverSettings(t_end=0.1), SolverSettings(t_end=0.1, adaptive=True)):
        integrate(unilateral, kneedyn.RectangularPulse(180.0, 0.05), settings=settings)
    out["then_events_s"] = time.perf_counter() - t

    t = time.perf_counter()
    settings = SolverSettings(t_end=0.1)
    runs = [prepare(model_elements(paper, kneedyn.RectangularPulse(a, 0.05)), settings) for a in (60.0, 80.0)]
    integrate_batch(runs, settings)
    out["then_batch_s"] = time.perf_counter() - t
    out["every_kernel_s"] = sum(out[k] for k in ("first_fixed_simulate_s", "then_adaptive_s", "then_events_s",
                                                 "then_batch_s"))
    out.update(_specialisations())
    if sites:
        ranked = sorted(stats.items(), key=lambda kv: -kv[1][1])
        out["inlined"] = [{"function": k, "sites": n, "seconds_incl": round(s, 1)} for k, (n, s) in ranked[:20]]
    return out


def _specialisations() -> dict:
    """How many (function, argument types) pairs of kneedyn's the stages compiled, and the functions
    compiled for more than one (a literal argument, say, types a callee a second time: each such
    copy is typed, lowered, optimized and emitted again). Read from the dispatchers, which hold
    what this process compiled (the cache was empty)."""
    from numba.core.registry import CPUDispatcher

    counts = {}
    seen = set()
    for name, module in list(sys.modules.items()):
        if name != "kneedyn" and not name.startswith("kneedyn."):
            continue
        for attr, obj in list(vars(module).items()):  # by the global's name: one factory makes several steppers
            if (isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name and obj.overloads
                    and id(obj) not in seen):
                seen.add(id(obj))
                counts[f"{name}.{attr}"] = len(obj.overloads)
    return {"compiled_specialisations": sum(counts.values()),
            "compiled_more_than_once": sorted(k for k, n in counts.items() if n > 1)}


def _wall(cmd: list[str], env: dict, cwd: str, repeat: int) -> float:
    walls = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t)
    return statistics.median(walls)


def measure(python: str, sites: bool = False, repeat: int = 5) -> dict:
    """Every figure of this script for the installation of ``python``, in a fresh cache."""
    python = str(Path(python).absolute())  # the children start in the cache directory
    with tempfile.TemporaryDirectory(prefix="kneedyn-numba-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        # Python's own bytecode cache as a user has it: an editable checkout under
        # PYTHONDONTWRITEBYTECODE would recompile its sources on every command (about 0.2 s of a
        # warm run), while an installed baseline has its .pyc files from pip
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        cmd = [python, __file__, "--child"] + (["--sites"] if sites else [])
        t = time.perf_counter()
        done = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True, cwd=cache)
        out = json.loads(done.stdout.strip().splitlines()[-1])
        out["process_s"] = time.perf_counter() - t
        cli = [python, "-m", "kneedyn.cli"]
        exe = Path(python).with_name("kneedyn")
        if exe.is_file():  # the installed command, as a user runs it
            cli = [str(exe)]
        out["warm_help_s"] = _wall(cli + ["--help"], env, cache, repeat)
        out["warm_run_s"] = _wall(cli + RUN_ARGS + ["--out", str(Path(cache) / "run.csv")], env, cache, repeat)
    return out


FIGURES = (("first_fixed_simulate_s", "first fixed-step simulate, empty cache [s]"),
           ("then_adaptive_s", "  then the adaptive kernels [s]"),
           ("then_events_s", "  then the contact events' kernels [s]"),
           ("then_batch_s", "  then the batch kernel [s]"),
           ("every_kernel_s", "every kernel, empty cache [s]"),
           ("compiled_specialisations", "  kneedyn functions compiled (each signature)"),
           ("warm_help_s", "warm `kneedyn --help` [s]"),
           ("warm_run_s", "warm `kneedyn run`, paper case [s]"))


def print_side_by_side(a: dict, b: dict, label: str) -> None:
    print("first compile and warm commands, each installation alone in an empty Numba cache:")
    print(f"  {'':44s} {'this checkout':>14s} {label[:14]:>14s}   ratio")
    for k, what in FIGURES:
        x, y = a.get(k), b.get(k)
        if x is None:
            continue
        fmt = "14d" if isinstance(x, int) else "14.2f"
        ys = f"{y:{fmt}}" if y is not None else f"{'-':>14s}"
        ratio = f"{x / y:5.2f}" if y else "    -"
        print(f"  {what:44s} {x:{fmt}} {ys}   {ratio}")
    for name, out in (("this checkout", a), (label, b)):
        if out.get("compiled_more_than_once"):
            print(f"  compiled more than once ({name}): {', '.join(out['compiled_more_than_once'])}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sites", action="store_true", help="count and time Numba's inlining per function")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each warm command (their median)")
    ap.add_argument("--python", default=sys.executable, help="the interpreter of the installation to time")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.sites)))
        return
    print(json.dumps(measure(args.python, args.sites, args.repeat), indent=1))


if __name__ == "__main__":
    main()
