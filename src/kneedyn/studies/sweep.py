"""Parameter sweeps on Dask: local worker processes or an existing scheduler.

A sweep writes into one directory:

- ``study.json``: the study spec, its fingerprint, the base model's parameters, the solver
  settings and the package version;
- ``design.parquet``: ``run_id`` and the parameter values of every run (SI);
- ``runs/part-NNNNNN.parquet``: one file per chunk of runs, one row per run: ``run_id``, the
  parameters, the summaries, ``status``, ``ok`` and ``error``. A chunk's file is written by the
  client, atomically, once its task is done: a stopped sweep resumes (``resume=True``) with the
  chunks that have no file, and a task that Dask reruns after losing a worker rewrites the same
  file with the same rows, so no row is lost or duplicated;
- ``series/run-NNNNNN.parquet``: the full table of each run, only with ``save_series``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json
import logging
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from .._version import __version__
from ..simulate import SolverSettings, model_elements, prepare
from ..errors import InputError, KneedynError
from ..tables import read_json
from ..model.knee import KneeModel
from ..solve.result import write_parquet
from ..solve.status import Status
from ..solve.result import BOOL_OUTPUTS, output_unit
from .parameters import parameter_unit, with_values
from .study import Study, drive_keywords



@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs to evaluate runs (shipped once to every worker)."""

    model: KneeModel | None
    load: dict[str, Any]
    names: tuple[str, ...]
    solver: "SolverSettings"
    evaluator: str
    outputs: tuple[str, ...]
    series_dir: str | None


def _row(rs: RunSpec, run_id: int, values: np.ndarray) -> dict[str, Any]:
    """A row's head: the run's id and its parameter values."""
    return {"run_id": int(run_id), **{n: float(v) for n, v in zip(rs.names, values)}}


def evaluate_run(rs: RunSpec, run_id: int, values: np.ndarray) -> dict[str, Any]:
    """One run's row; failures become a row with ``ok = False`` and the reason."""
    from ..simulate import integrate, simulate

    row = _row(rs, run_id, values)
    if rs.evaluator == "ishigami":
        from SALib.test_functions import Ishigami

        row.update(y=float(Ishigami.evaluate(np.asarray(values, dtype=float)[None, :])[0]), status="END_TIME", ok=True, error="")
        return row
    try:
        model, load = with_values(rs.model, rs.load, rs.names, values)
        drive = drive_keywords(model, load)
        if rs.series_dir is not None:
            keywords = {f.name: getattr(rs.solver, f.name) for f in dataclasses.fields(rs.solver)}
            res = simulate(model, throw=False, **drive, **keywords)
            res.save(Path(rs.series_dir) / f"run-{run_id:06d}.parquet")
            summ, status, message = res.summary(), res.metadata["status"], res.message
        else:
            raw = integrate(model, settings=rs.solver, **drive)
            summ = raw.summary()
            status, message = raw.status.name, raw.message
        ok = not Status[status].is_error
        row.update({k: summ.get(k) for k in rs.outputs})
        row.update(status=status, ok=ok, error="" if ok else message)
    except KneedynError as exc:
        row.update({k: None for k in rs.outputs})
        row.update(status="INPUT_ERROR", ok=False, error=str(exc))
    return row


def batched(rs: RunSpec) -> bool:
    """Whether a chunk's runs go through one compiled call (:func:`batch_rows`): the model's
    fixed-step runs, summaries kept, no series written, no patella (whose outputs a raw run adds)."""
    return (rs.evaluator == "knee" and rs.series_dir is None and not rs.solver.adaptive and not rs.solver.genalpha and rs.model is not None
            and rs.model.patella is None)


def prepare_run(rs: RunSpec, values: np.ndarray):
    """A run's set-up for the batch: its element tables, and what the compiled stepper takes
    (:func:`kneedyn.simulate.prepare`), from the base model with the run's parameter ``values``.
    Raises :class:`~kneedyn.errors.KneedynError` for a run that cannot be set up."""
    model, load = with_values(rs.model, rs.load, rs.names, values)
    el = model_elements(model, **drive_keywords(model, load))
    return el, prepare(el, rs.solver)


def batch_rows(rs: RunSpec, run_ids: np.ndarray, values: np.ndarray) -> list[dict[str, Any]]:
    """:func:`evaluate_run`'s rows for a chunk, its runs integrated and summarized in one compiled
    call (:func:`kneedyn.simulate.integrate_batch`): the same values, without the Python around
    every run. A failed run's row has the message of the run alone (:func:`kneedyn.simulate.run_message`);
    a run that cannot be set up is evaluated alone for its message."""
    from ..simulate import integrate_batch, run_message
    from ..solve.batch import HEAD
    from ..solve.result import summary_dict

    rows: list[dict[str, Any] | None] = [None] * len(run_ids)
    prepared, where, els = [], [], []
    for j, (i, v) in enumerate(zip(run_ids, values)):
        try:
            el, run = prepare_run(rs, v)
            prepared.append(run)
        except KneedynError:
            rows[j] = evaluate_run(rs, int(i), v)
            continue
        where.append(j)
        els.append(el)
    out = integrate_batch(prepared, rs.solver, els) if prepared else None
    if out is None:  # another structure in the chunk (or none left): one by one
        for j in where:
            rows[j] = evaluate_run(rs, int(run_ids[j]), values[j])
    else:
        names = [f.name for f in els[0].forces]
        for j, el, o in zip(where, els, out):
            status = Status(int(o[0]))
            turning = {"time": float(o[6]), "flexion": float(o[7])} if o[4] >= 0 else None
            summ = summary_dict(names, o[len(HEAD):], status.name, turning)
            row = _row(rs, run_ids[j], values[j])
            row.update({k: summ.get(k) for k in rs.outputs})
            ok = not status.is_error
            message = "" if ok else run_message(el, rs.solver, status, int(o[1]), int(o[2]), float(o[3]), summ["end_flexion"])
            row.update(status=status.name, ok=ok, error=message)
            rows[j] = row
    return rows


def run_chunk(rs: RunSpec, run_ids: np.ndarray, values: np.ndarray) -> pd.DataFrame:
    """Evaluate a chunk of runs (a Dask task)."""
    if batched(rs):
        rows = batch_rows(rs, run_ids, values)
    else:
        rows = [evaluate_run(rs, int(i), v) for i, v in zip(run_ids, values)]
    return rows_frame(rows, rs)


def rows_frame(rows: list[dict[str, Any]], rs: RunSpec) -> pd.DataFrame:
    """Rows with one fixed schema, whatever the chunk held (so parts concatenate)."""
    df = pd.DataFrame(rows)
    outputs = ("y",) if rs.evaluator == "ishigami" else rs.outputs
    for col in outputs:
        if col not in df:
            df[col] = None
        df[col] = df[col].astype("boolean") if col in BOOL_OUTPUTS else pd.to_numeric(df[col], errors="coerce").astype("float64")
    df["run_id"] = df["run_id"].astype("int64")
    df["ok"] = df["ok"].astype(bool)
    df["status"] = df["status"].astype(str)
    df["error"] = df["error"].astype(str)
    return df[["run_id", *rs.names, *outputs, "status", "ok", "error"]]


@dataclass
class SweepStats:
    total_runs: int
    computed_runs: int
    skipped_runs: int
    failed_runs: int
    elapsed_s: float

    @property
    def rate(self) -> float:
        return self.computed_runs / self.elapsed_s if self.elapsed_s > 0 else float("nan")


def read_runs(out_dir: str | Path, columns: list[str] | None = None) -> pd.DataFrame:
    """All rows written so far, ordered by ``run_id`` (only ``columns`` if given)."""
    parts = sorted((Path(out_dir) / "runs").glob("part-*.parquet"))
    if not parts:
        return pd.DataFrame()
    cols = None if columns is None else ["run_id", *[c for c in columns if c != "run_id"]]
    import pyarrow as pa

    frames = []
    for p in parts:
        try:
            frames.append(pd.read_parquet(p, columns=cols))
        except (pa.ArrowInvalid, OSError) as exc:
            raise InputError(str(p), f"this part of the sweep cannot be read ({exc}); delete it and run again with --resume "
                             "(its runs are computed again).") from None
    return pd.concat(frames, ignore_index=True).sort_values("run_id", ignore_index=True)


def _prepare_dir(study: Study, out: Path, resume: bool) -> None:
    meta_path = out / "study.json"
    fp = study.fingerprint()
    if meta_path.exists():
        old = read_json(meta_path, "the sweep's study.json")
        if not resume:
            raise InputError("--out", f"{out} already holds a sweep; use --resume to continue it or choose another directory.")
        if old.get("fingerprint") != fp:
            raise InputError("--resume", f"{out} holds a different study (fingerprint {old.get('fingerprint')} vs {fp}); "
                             "a resumed sweep must use the same study file.")
        return
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    meta = {"package": "kneedyn", "version": __version__, "fingerprint": fp, "study": json.loads(study.to_json()),
            "n_runs": study.n_runs, "parameters": study.names,
            "problem": study.problem() if study.bounds else None,
            "base_model": study.model.to_dict() if study.model is not None else None,
            "units": {**{p: parameter_unit(p, study.model) for p in study.names},
                      **({o: output_unit(o) for o in study.spec.outputs.summaries} if study.model is not None else {"y": "1"}),
                      "run_id": "1", "status": "text", "ok": "bool", "error": "text"}}
    study.design_frame().to_parquet(out / "design.parquet", index=False)
    tmp = meta_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(meta, indent=2, sort_keys=True, default=str))
    os.replace(tmp, meta_path)


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while worker processes start: a Python process that starts with SIGINT
    ignored keeps it so, so Ctrl-C in the terminal (sent to the whole process group) reaches
    the client, which shuts the cluster down, instead of raising KeyboardInterrupt tracebacks in
    every worker. Outside the main thread (where signals cannot be set) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def _quiet(logger: str):
    log = logging.getLogger(logger)
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


def _close(client, cluster, interrupted: bool) -> None:
    """Close the client and the local cluster. After Ctrl-C the chunks in flight are dropped
    (their parts were never written): the workers go first, so that no task is cancelled under
    them, and without the scheduler's and nannies' warnings about what that ends."""
    if not interrupted:
        client.close()
        if cluster is not None:
            cluster.close()
        return
    with _quiet("distributed"):
        if cluster is not None:
            cluster.close(timeout=10)
        client.close()


def run_sweep(
    study: Study,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int, int], None] | None = None,
    connect_timeout: float = 10.0,
    processes: bool = False,
) -> SweepStats:
    """Run every missing chunk of ``study`` on Dask and stream the rows into ``out_dir``.

    ``scheduler``: address of an existing Dask scheduler (``tcp://host:port``: a cluster of any
    size). Otherwise a :class:`dask.distributed.LocalCluster` on this machine is started and
    closed: by default one worker with ``workers`` threads (default: all cores) in this process,
    which the compiled solvers (``nogil``) keep busy in parallel without the start-up of worker
    processes; ``processes=True``: ``workers`` single-threaded worker processes instead.
    ``progress(done, failed, total)`` is called after every chunk.
    """
    from ..extras import require

    require("distributed")
    from dask.distributed import Client, LocalCluster, as_completed

    if workers is not None and workers < 1:
        raise InputError("--workers", f"the number of worker processes must be >= 1, got {workers}.")
    out = Path(out_dir)
    _prepare_dir(study, out, resume)
    cs = study.spec.study.chunk_size
    n = study.n_runs
    chunks = [(k, np.arange(k * cs, min((k + 1) * cs, n))) for k in range((n + cs - 1) // cs)]
    done = {int(p.stem.split("-")[1]) for p in (out / "runs").glob("part-*.parquet")}
    todo = [(k, ids) for k, ids in chunks if k not in done]
    prior = read_runs(out, columns=["ok"]) if done else pd.DataFrame()
    skipped = len(prior)
    failed = int((~prior["ok"]).sum()) if skipped else 0
    series_dir = None
    if study.spec.study.save_series:
        series_dir = str((out / "series").resolve())
        Path(series_dir).mkdir(exist_ok=True)
    rs = RunSpec(study.model, study.load, tuple(study.names), study.spec.solver, study.spec.study.evaluator,
                 tuple(study.spec.outputs.summaries), series_dir)
    t0 = time.perf_counter()
    computed = 0
    if progress is not None:
        progress(skipped, failed, n)
    if not todo:
        return SweepStats(n, 0, skipped, failed, 0.0)
    cluster = None
    if scheduler is None:
        # The worker processes inherit the ignored SIGINT: Ctrl-C reaches the client alone. Their
        # warnings (a task cancelled as the cluster closes) are silenced; errors still show.
        # No dashboard. The scheduler still serves HTTP (its health and metrics routes), on 8787
        # unless told otherwise, and warns that the port is taken when another cluster holds it:
        # a free port on the loopback instead.
        nw = workers or os.cpu_count() or 1
        quiet = dict(dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                     silence_logs=logging.ERROR)
        with _sigint_ignored():
            if processes:
                cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True, host="127.0.0.1", **quiet)
            else:
                cluster = LocalCluster(n_workers=1, threads_per_worker=nw, processes=False, **quiet)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=f"{connect_timeout}s")
        except OSError as exc:
            raise InputError("--scheduler", f"cannot reach the Dask scheduler at {scheduler} ({exc}).") from None
    interrupted = False
    try:
        shipped = [client.scatter(rs, broadcast=True, hash=False)]  # [0]: the RunSpec on the workers
        part_meta = read_json(out / "study.json", "the sweep's study.json")  # model, solver, version in every part
        fp = study.fingerprint()
        pending = iter(todo)
        keys: dict[str, int] = {}
        ids_of = dict(todo)
        attempts: dict[int, int] = {}

        def submit(k: int, ids: np.ndarray):
            attempts[k] = attempts.get(k, 0) + 1
            fut = client.submit(run_chunk, shipped[0], ids, study.design[ids], key=f"kneedyn-{fp}-chunk-{k}-{attempts[k]}",
                                retries=3, pure=False)
            keys[fut.key] = k
            return fut

        # The first chunk runs alone: one worker compiles the kernel (or loads Numba's cache)
        # and the others then load the cache instead of compiling it again. After it, a
        # bounded window of chunks stays in flight, so the client's memory does not grow with
        # the size of the sweep.
        # Threads of this process share its compiled code: all of the window starts at once.
        window = 4 * max(1, sum(client.nthreads().values()))
        first = [submit(*next(pending))]
        if scheduler is None and not processes:
            first += [submit(*c) for c in itertools.islice(pending, window - 1)]
        ac = as_completed(first, with_results=True)
        for fut, frame in ac:
            k = keys.pop(fut.key)
            if not isinstance(frame, pd.DataFrame):
                # the chunk's future was cancelled: a killed worker can take the scattered
                # RunSpec with it, and every task that needs it is then cancelled too. Ship the
                # RunSpec again and submit the chunk again, a few times at most.
                if attempts[k] >= 5:
                    raise KneedynError(f"chunk {k} of the sweep failed {attempts[k]} times ({frame!r}); the finished "
                                       "chunks are kept: continue with --resume.")
                shipped[0] = client.scatter(rs, broadcast=True, hash=False)
                ac.add(submit(k, ids_of[k]))
                continue
            path = out / "runs" / f"part-{k:06d}.parquet"
            tmp = path.with_suffix(".tmp")
            write_parquet(frame, tmp, {**part_meta, "chunk": k})
            os.replace(tmp, path)
            computed += len(frame)
            failed += int((~frame["ok"]).sum())
            fut.release()
            del frame
            while ac.count() < window:
                nxt = next(pending, None)
                if nxt is None:
                    break
                ac.add(submit(*nxt))
            if progress is not None:
                progress(skipped + computed, failed, n)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        _close(client, cluster, interrupted)
    return SweepStats(n, computed, skipped, failed, time.perf_counter() - t0)
