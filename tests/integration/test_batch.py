"""A sweep's chunk in one compiled call (``integrate_batch``) against its runs one by one."""

import numpy as np
import pandas as pd
import pytest

import kneedyn
from kneedyn.simulate import SolverSettings, integrate, integrate_batch, model_elements, prepare
from kneedyn.solve.result import known_outputs, summarize
from kneedyn.solve.summary import column, summary_vector, summary_width
from kneedyn.studies.study import Study
from kneedyn.studies.sweep import RunSpec, batch_rows, batched, evaluate_run, rows_frame


def spec_of(study: Study) -> RunSpec:
    outputs = tuple(known_outputs([lig.name for lig in study.model.ligaments]))
    return RunSpec(study.model, study.load, tuple(study.names), study.spec.solver, study.spec.study.evaluator, outputs, None)


def one_by_one(rs: RunSpec, ids, values) -> pd.DataFrame:
    return rows_frame([evaluate_run(rs, int(i), v) for i, v in zip(ids, values)], rs)


def mixed_study(**solver) -> Study:
    """Turning points, the flexion limit (the largest loads), a refused model (a negative mass)."""
    return Study.from_dict({
        "study": {"name": "mixed"},
        "load": {"shape": "rect", "amplitude": 60.0, "duration": 0.05},
        "solver": {"t_end": 0.3, "stop_at_turning_point": True, **solver},
        "design": {"method": "grid"},
        "parameters": {"load.amplitude": {"values": [20.0, 60.0, 180.0, 400.0]},
                       "tibia.mass": {"values": [2.2, 3.0, -1.0]},
                       "ligaments.MC.tibia_x": {"values": [-0.01, 0.0]}},
    })


def test_a_batched_chunk_gives_the_rows_of_its_runs_one_by_one_bit_for_bit():
    study = mixed_study()
    rs = spec_of(study)
    assert batched(rs)
    ids = np.arange(study.n_runs)
    a = one_by_one(rs, ids, study.design)
    b = rows_frame(batch_rows(rs, ids, study.design), rs)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # the cases the chunk was meant to hold are there
    assert {"TURNING_POINT", "FLEXION_LIMIT", "INPUT_ERROR"} <= set(a["status"])
    assert a["reached_hyperextension"].any() and a["turning_time"].notna().any()


def test_failed_runs_in_a_batch_keep_their_reason_and_their_summaries_so_far():
    """Runs whose contact would have to pull fail inside the compiled batch: their rows (message,
    the summaries up to the failure) are those of the run alone."""
    study = mixed_study(unilateral=True)
    rs = spec_of(study)
    ids = np.arange(study.n_runs)
    a = one_by_one(rs, ids, study.design)
    b = rows_frame(batch_rows(rs, ids, study.design), rs)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    tension = b[b["status"] == "CONTACT_TENSION"]
    assert len(tension) and tension["error"].str.contains("would have to pull").all() and tension["peak_F_AC"].notna().all()


def test_batch_of_a_rigid_unilateral_knee_equals_its_runs():
    """A model whose contact separates: events and their work space live in the batch too."""
    model = kneedyn.load_preset("moeinzadeh1983-unilateral")
    settings = SolverSettings(t_end=0.15)
    runs, singles, els = [], [], []
    for amp in (60.0, 180.0, 400.0):
        el = model_elements(model, kneedyn.RectangularPulse(amp, 0.05))
        runs.append(prepare(el, settings))
        els.append(el)
        raw = integrate(model, kneedyn.RectangularPulse(amp, 0.05), settings=settings)
        singles.append(raw)
    out = integrate_batch(runs, settings, els)
    for o, raw in zip(out, singles):
        assert int(o[0]) == int(raw.status) and int(o[1]) == raw.rows - 1 and int(o[5]) == len(raw.events)
        s = raw.summary()
        names = [f.name for f in raw.elements.forces]
        v = o[8:]
        assert [v[2 * k] for k in range(len(names))] == [s[f"peak_F_{n}"] for n in names]
        assert v[2 * len(names)] == s["peak_N"] and v[2 * len(names) + 2] == s["min_N"]


def test_runs_of_other_structures_are_not_batched():
    settings = SolverSettings(t_end=0.01)
    a = prepare(model_elements(kneedyn.load_preset("moeinzadeh1983"), kneedyn.RectangularPulse(60.0, 0.05)), settings)
    b = prepare(model_elements(kneedyn.load_preset("knee-with-patella")), settings)
    assert integrate_batch([a, b], settings) is None
    with pytest.raises(ValueError, match="fixed-step"):
        integrate_batch([a], SolverSettings(t_end=0.01, adaptive=True))


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_summary_keeps_numpys_argmax_and_min(seed):
    """First maximum on ties, and a NaN is both a column's peak and its least value, as NumPy's."""
    rng = np.random.default_rng(seed)
    rows = 50
    lf = np.round(rng.normal(size=(rows, 3)), 1)  # rounded: ties
    t, flex, n = np.arange(rows) * 1e-4, rng.normal(size=rows), np.round(rng.normal(size=rows), 1)
    if seed % 2:
        lf[rng.integers(rows), 1] = np.nan
        n[rng.integers(rows)] = np.nan
    v = np.empty(summary_width(3))
    summary_vector(column(t), column(flex), column(n), 0, np.ascontiguousarray(lf), rows, v)
    for k in range(3):
        assert v[2 * k] == pytest.approx(lf[:, k][lf[:, k].argmax()], nan_ok=True)
        assert v[2 * k + 1] == t[lf[:, k].argmax()]
    s = summarize(t, flex, n, {"a": lf[:, 0], "b": lf[:, 1], "c": lf[:, 2]}, "END_TIME", None)
    assert s["t_peak_N"] == t[n.argmax()] and s["min_flexion"] == flex.min()
    assert (s["min_N"] == n.min()) or (np.isnan(s["min_N"]) and np.isnan(n.min()))


def test_newton_failures_in_a_batch_give_the_message_and_summaries_of_the_run_alone():
    """One Newton iteration per step is too few for the larger loads: those runs fail inside the
    compiled batch at their own steps, and their rows (the sentence with the step, the time and the
    residual, the summaries of the rows before) equal those of each run alone."""
    import dataclasses

    from kneedyn.solve.newmark import NewtonSettings

    study = mixed_study()
    rs = spec_of(study)
    rs = dataclasses.replace(rs, solver=dataclasses.replace(rs.solver, newton=NewtonSettings(max_iter=1)))
    ids = np.arange(study.n_runs)
    a = one_by_one(rs, ids, study.design)
    b = rows_frame(batch_rows(rs, ids, study.design), rs)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    failed = b[b["status"] == "NEWTON_FAILED"]
    assert len(failed) and failed["error"].str.contains("did not converge at step").all()
    assert failed["peak_F_AC"].notna().all() and (b["status"] != "NEWTON_FAILED").any()
