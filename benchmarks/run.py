"""kneedyn benchmark: prints figures, asserts nothing.

    make bench                                    # this checkout and the baseline commit, side by side
    .venv/bin/python benchmarks/run.py            # kernel, reference, 2,000- and 10,000-run sweeps (threads, processes)
    .venv/bin/python benchmarks/run.py --runs 2000 --modes threads
    .venv/bin/python benchmarks/run.py --baseline OTHER/bin/python   # + the kernel of another install

0. with ``--baseline PYTHON``: the first compile of every kernel and the warm ``kneedyn --help``
   and ``kneedyn run`` (:mod:`benchmarks.compile_time`), this checkout and then the baseline,
   each alone in an empty Numba cache, side by side; then the kernel timing (:mod:`benchmarks.kernel`) run alternately by
   this checkout's interpreter and the baseline's, rounds interleaved so that both see the same
   machine state; the medians of the rounds side by side;

1. one 0.5 s paper case (rectangular 60 N, 0.05 s) at dt = 1e-4 s (5,000 steps) with the
   compiled kernel, after warm-up: the stepper alone and the full ``simulate`` (table included);
2. the same case with the minimal-coordinate reference solver at its verification tolerance,
   producing the same table on the same time grid;
3. adaptive against fixed steps on the paper's four cases (:mod:`benchmarks.adaptive`);
4. sweeps (the shipped Sobol study, ``n`` chosen for the requested number of runs) as `kneedyn
   sweep` runs them, in their own process, on a local Dask cluster of threads or of worker
   processes: wall time with start-up, efficiency against the single-run kernel, the steady
   state from the first part file to the last, the client's memory; with ``--baseline``, each
   sweep is run by the baseline installation right after this checkout's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import statistics
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import psutil

import kneedyn
from kneedyn.simulate import SolverSettings, integrate
from kneedyn.solve.reference import simulate_reference
from kneedyn.studies.sweep import read_runs


def read_runs_part(path: Path):
    """One part file's run ids."""
    import pandas as pd

    return pd.read_parquet(path, columns=["run_id"])


ROOT = Path(__file__).resolve().parents[1]


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), out


def side_by_side(baseline: str, label: str, rounds: int) -> dict:
    """Kernel medians of this checkout and a baseline installation, timed in interleaved rounds."""
    script = str(ROOT / "benchmarks" / "kernel.py")
    baseline = str(Path(baseline).absolute())  # relative to the caller; the runs start in /
    runs: dict[str, list[dict]] = {"this": [], label: []}
    for _ in range(rounds):
        for name, py in (("this", sys.executable), (label, baseline)):
            out = subprocess.run([py, script, "--repeat", "30"], capture_output=True, text=True, check=True, cwd="/")
            runs[name].append(json.loads(out.stdout.strip().splitlines()[-1]))
    summary = {}
    for name, rs in runs.items():
        summary[name] = {k: statistics.median(r[k] for r in rs) for k in ("kernel_ms", "integrate_ms", "simulate_ms")}
        summary[name].update(version=rs[0]["version"], file=rs[0]["file"], steps=rs[0]["steps"],
                             newton_iterations=rs[0]["newton_iterations"])
    a, b = summary["this"], summary[label]
    print(f"side by side, {rounds} interleaved rounds x 30 runs, one 0.5 s paper case ({a['steps']} steps):")
    print(f"  {'':28s} {'this checkout':>14s} {label[:12]:>14s}   ratio")
    for k, what in (("kernel_ms", "compiled stepper [ms]"), ("integrate_ms", "integrate() [ms]"), ("simulate_ms", "simulate() with table [ms]")):
        print(f"  {what:28s} {a[k]:14.2f} {b[k]:14.2f}   {a[k] / b[k]:5.2f}")
    print(f"  Newton iterations: {a['newton_iterations']} (this) vs {b['newton_iterations']} ({label})")
    for case in runs["this"][0].get("adaptive", {}):
        if case not in runs[label][0].get("adaptive", {}):
            continue
        for name, rs in runs.items():
            summary[name].setdefault("adaptive", {})[case] = {
                "kernel_ms": statistics.median(r["adaptive"][case]["kernel_ms"] for r in rs),
                "rows": rs[0]["adaptive"][case]["rows"], "newton_iterations": rs[0]["adaptive"][case]["newton_iterations"]}
        x, y = summary["this"]["adaptive"][case], summary[label]["adaptive"][case]
        print(f"  {'adaptive, ' + case + ' [ms]':28s} {x['kernel_ms']:14.2f} {y['kernel_ms']:14.2f}   "
              f"{x['kernel_ms'] / y['kernel_ms']:5.2f}   (rows {x['rows']} / {y['rows']}, Newton iterations "
              f"{x['newton_iterations']} / {y['newton_iterations']})")
    if all("generalized_alpha" in r for r in runs["this"]):  # this checkout's two integrators, alternated run by run
        ga = {k: statistics.median(r["generalized_alpha"]["kernel_ms"][k] for r in runs["this"])
              for k in ("newmark", "generalized-alpha")}
        summary["this"]["generalized_alpha"] = ga
        print(f"  this checkout, alternated: paper's rule {ga['newmark']:.2f} ms, generalized-alpha rho_inf 0.9 "
              f"{ga['generalized-alpha']:.2f} ms ({ga['generalized-alpha'] / ga['newmark']:.2f}; Newton iterations "
              f"{runs['this'][0]['generalized_alpha']['newton_iterations']})")
    return summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, nargs="+", default=[2000, 10000], help="runs in each sweep (multiples of 10)")
    ap.add_argument("--modes", nargs="+", default=["threads", "processes"], choices=["threads", "processes"],
                    help="local worker kinds to time")
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--baseline", default=None, help="python of a baseline installation: its kernel is timed side by side")
    ap.add_argument("--baseline-label", default="baseline")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds of the side-by-side kernel timing")
    ap.add_argument("--no-compile", action="store_true",
                    help="skip the first-compile and warm-command figures (benchmarks/compile_time.py)")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # each figure as soon as it is measured, also into a file
    figures: dict = {}
    if args.baseline and not args.no_compile:
        from compile_time import measure, print_side_by_side  # benchmarks/compile_time.py, beside this file

        # one installation after the other, each alone in an empty Numba cache
        figures["compile"] = {"this": measure(sys.executable)}
        print("this checkout:", json.dumps(figures["compile"]["this"]))
        figures["compile"][args.baseline_label] = measure(args.baseline)
        print_side_by_side(figures["compile"]["this"], figures["compile"][args.baseline_label], args.baseline_label)
    if args.baseline:
        figures["side_by_side"] = side_by_side(args.baseline, args.baseline_label, args.rounds)

    model = kneedyn.load_preset("moeinzadeh1983")
    pulse = kneedyn.RectangularPulse(60.0, 0.05)
    kneedyn.simulate(model, force=pulse, t_end=0.5)  # warm-up: compile or load the cache
    simulate_reference(model, force=pulse, t_end=0.01)

    k_med, k_min, raw = timed(lambda: integrate(model, pulse, settings=SolverSettings(t_end=0.5)), 30)
    s_med, s_min, res = timed(lambda: kneedyn.simulate(model, force=pulse, t_end=0.5), 30)
    r_med, r_min, ref = timed(lambda: simulate_reference(model, force=pulse, t_eval=res.table["time"].to_numpy()), 3)
    dflex = float(np.abs(res.table["flexion"] - ref.table["flexion"]).max())
    figures |= {
        "steps": raw.rows - 1,
        "newton_iterations": int(raw.IT.sum()),
        "kernel_ms_median": k_med * 1e3, "kernel_ms_min": k_min * 1e3,
        "simulate_ms_median": s_med * 1e3,
        "reference_ms_median": r_med * 1e3,
        "speed_ratio_kernel_vs_reference": r_med / k_med,
        "speed_ratio_simulate_vs_reference": r_med / s_med,
        "max_abs_dflexion_deg": dflex,
    }
    print(f"one 0.5 s case, {raw.rows - 1} steps, {int(raw.IT.sum())} Newton iterations")
    print(f"  kernel (integrate)          {k_med * 1e3:8.2f} ms median  ({k_min * 1e3:.2f} min)")
    print(f"  simulate (with table)       {s_med * 1e3:8.2f} ms median")
    print(f"  reference (DOP853, rtol 1e-11, same table)  {r_med * 1e3:8.2f} ms median")
    print(f"  speed ratio reference/kernel   {r_med / k_med:6.1f}x   (reference/simulate {r_med / s_med:.1f}x); "
          f"max |d flexion| = {dflex:.2e} deg")

    from adaptive import adaptive_figures  # benchmarks/adaptive.py, beside this file

    figures["adaptive"] = adaptive_figures()

    pythons = [("this", sys.executable)] + ([(args.baseline_label, args.baseline)] if args.baseline else [])
    for label, py in pythons:  # the shipped study once, not timed: the batch kernel compiled or loaded
        with tempfile.TemporaryDirectory() as tmp:
            warm = subprocess.run([py, "-W", "ignore", "-m", "kneedyn.cli", "sweep",
                                   str(ROOT / "examples" / "sobol_attachments.toml"), "--out", str(Path(tmp) / "warm"),
                                   "--workers", str(args.workers)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        print(f"warm-up sweep [{label}]: exit code {warm.returncode}")
    for runs in args.runs:
        for mode in args.modes:
            for label, py in pythons:  # the baseline's sweep right after this checkout's: the same machine state
                fig = sweep_figures(runs, mode, args.workers, py, label)
                figures.setdefault("sweeps", []).append(fig)
    print(f"kneedyn {kneedyn.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} cores")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


def study_kernel_ms(text: str, sample: int = 200, passes: int = 3) -> float:
    """The single-run kernel time [ms] of the study's own runs (a sample of its design), one
    after the other in this process: the work a sweep has to do, without any overhead. The
    median of ``passes`` passes' means (this machine's speed drifts by 10-30 % from minute to
    minute)."""
    from kneedyn.studies.parameters import with_value
    from kneedyn.studies.study import Study, pulse_from

    study = Study.from_dict(tomllib.loads(text))
    rows = np.linspace(0, study.n_runs - 1, min(sample, study.n_runs)).astype(int)
    runs = []
    for i in rows:
        model, load = study.model, dict(study.load)
        for path, v in zip(study.names, study.design[i]):
            model, load = with_value(model, load, path, v)
        runs.append((model, pulse_from(load)))
    means = [np.mean([integrate(m, f, settings=study.spec.solver).wall for m, f in runs]) for _ in range(passes)]
    return float(np.median(means)) * 1e3


def sweep_figures(n_runs_asked: int, mode: str, workers: int, python: str = sys.executable, label: str = "this") -> dict:
    """``kneedyn sweep`` of the shipped Sobol study with about ``n_runs_asked`` runs, in its own
    process (start-up included), with thread or process workers, run by ``python`` (this
    checkout's, or a baseline installation's). The efficiency's kernel time is this checkout's
    single-run kernel (the stepper's arithmetic is the same in both unless a baseline changed it)."""
    text = (ROOT / "examples" / "sobol_attachments.toml").read_text()
    n_base = max(1, n_runs_asked // 10)
    text = text.replace("n = 256 ", f"n = {n_base} ")
    assert tomllib.loads(text)["design"]["n"] == n_base
    kernel_ms = study_kernel_ms(text)
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "study.toml"
        f.write_text(text)
        out = Path(tmp) / "out"
        # the sweep runs as the user runs it, `kneedyn sweep`, in its own process: its resident
        # memory (the client's, without the worker processes) is sampled every 0.2 s
        cmd = [str(Path(python).absolute()), "-W", "ignore", "-m", "kneedyn.cli", "sweep", str(f), "--out", str(out), "--workers", str(workers)]
        if mode == "processes":
            cmd.append("--processes")
        t = time.perf_counter()
        t_epoch = time.time()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ps = psutil.Process(proc.pid)
        peak = 0.0
        while proc.poll() is None:
            try:
                peak = max(peak, ps.memory_info().rss / 2**20)
            except psutil.NoSuchProcess:
                break
            time.sleep(0.2)
        wall = time.perf_counter() - t
        runs = read_runs(out)
        # the steady state: from the first part written to the last (start-up and the first
        # chunks excluded), the runs of every part but the first
        parts = sorted((p.stat().st_mtime, len(read_runs_part(p))) for p in (out / "runs").glob("part-*.parquet"))
    if not parts:  # e.g. a baseline installed without the studies extra
        print(f"sweep [{label}] ({mode}): no run finished (exit code {proc.returncode}): `{' '.join(cmd)}`")
        return {"install": label, "sweep_mode": mode, "sweep_runs": 0, "sweep_exit_code": proc.returncode}
    n_runs = len(runs)
    efficiency = n_runs * kernel_ms * 1e-3 / (wall * workers)
    t_first = parts[0][0] - t_epoch
    steady_runs = sum(n for _, n in parts[1:])
    steady_wall = parts[-1][0] - parts[0][0]
    steady = steady_runs * kernel_ms * 1e-3 / (steady_wall * workers) if steady_wall > 0 else float("nan")
    fig = {
        "install": label, "sweep_mode": mode, "sweep_runs": n_runs, "sweep_failed": int((~runs["ok"]).sum()) if n_runs else None,
        "sweep_workers": workers, "sweep_wall_s": wall, "sweep_runs_per_s": n_runs / wall,
        "sweep_ms_per_run_wall": wall / max(n_runs, 1) * 1e3, "study_kernel_ms_per_run": kernel_ms,
        "sweep_efficiency": efficiency, "client_peak_rss_mb": peak, "sweep_exit_code": proc.returncode,
        "first_part_s": t_first, "steady_efficiency": steady,
    }
    print(f"sweep [{label}] (kneedyn sweep, {workers} worker {mode}): {n_runs} runs, {fig['sweep_failed']} failed, "
          f"{wall:.2f} s wall including start-up: {n_runs / wall:.1f} runs/s; the study's kernel {kernel_ms:.2f} ms per run: "
          f"efficiency {efficiency:.2f} (runs x kernel time / (wall x workers))")
    print(f"  first part written {t_first:.2f} s after the start; from it to the last part: efficiency {steady:.2f}")
    print(f"  client peak resident memory {peak:.0f} MB (summaries kept; no series written)")
    return fig


if __name__ == "__main__":
    main()
