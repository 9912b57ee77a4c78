"""The paper preset's results do not change.

The fixtures in ``tests/fixtures/regression/`` are the output of the code *before* the model
layer was redesigned (kneedyn 0.1.0 at commit 3d082f1, see ``cases.json``): the paper preset
under rect 60 N 0.05 s, exp-sine 60 N 0.15 s and rect 180 N 0.05 s, dt = 1e-4 s, until -6 deg,
a profile's domain end or 0.6 s. They are kept to prove that refactors change nothing: every
column must agree within 1e-7 of its peak magnitude (round-off, and the discrete Newton
stopping rule flipping an iteration, may move results by that much; anything larger is a
change of physics and must be found, not tolerated), and the row count, the status and the
turning point must be the same.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import kneedyn

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "regression"
CASES = {k: v for k, v in json.loads((FIXTURES / "cases.json").read_text()).items() if not k.startswith("_")}
LOADS = {"rect": kneedyn.RectangularPulse, "expsine": kneedyn.ExpSinePulse}


@pytest.mark.parametrize("name", sorted(CASES))
def test_paper_preset_reproduces_the_pre_redesign_tables(paper_model, name):
    case = CASES[name]
    ld = case["load"]
    load = LOADS[ld["shape"]](ld["amplitude"], ld["duration"])
    res = kneedyn.simulate(paper_model, force=load, t_end=0.6, dt=1e-4, stop_flexion_deg=-6.0)
    old = pd.read_parquet(FIXTURES / f"{name}.parquet")
    assert res.metadata["status"] == case["status"]
    assert len(res.table) == len(old) == case["steps"] + 1
    assert res.metadata.get("turning_point") == case["turning_point"]
    for col in old.columns:
        new = res.table[col].to_numpy(dtype=float)
        ref = old[col].to_numpy(dtype=float)
        peak = max(np.abs(ref).max(), 1e-300)
        assert np.abs(new - ref).max() <= 1e-7 * peak, f"{col} moved by {np.abs(new - ref).max() / peak:.2e} of its peak"
    assert res.metadata["newton_iterations"] == case["newton_iterations"]


ADAPTIVE = {k: v for k, v in json.loads((FIXTURES / "adaptive.json").read_text()).items() if not k.startswith("_")}


@pytest.mark.parametrize("name", sorted(ADAPTIVE))
def test_adaptive_steps_reproduce_their_fixtures(name):
    """The error-controlled steps make the same choices as when the fixtures were written
    (``write_adaptive.py``): every accepted and rejected step, so the same rows, iterations and
    step lengths, and the motion within the round-off bound above."""
    case = ADAPTIVE[name]
    res = kneedyn.simulate(kneedyn.load_preset(case["preset"]), force=kneedyn.RectangularPulse(case["amplitude_N"], 0.05),
                           t_end=0.6, stop_at_turning_point=True, adaptive=True)
    old = pd.read_parquet(FIXTURES / f"{name}.parquet")
    steps = res.metadata["solver"]["adaptive"]["steps"]
    assert res.metadata["status"] == case["status"]
    assert len(res.table) == len(old) == case["rows"]
    assert res.metadata["newton_iterations"]["total"] == case["newton_iterations"]
    for key in ("accepted", "rejected", "rejected_iterations"):
        assert steps[key] == case["steps"][key], key
    for key in ("smallest_step_s", "largest_step_s", "time_s"):
        assert steps[key] == pytest.approx(case["steps"][key], rel=1e-9), key
    for col in old.columns:
        new = res.table[col].to_numpy(dtype=float)
        ref = old[col].to_numpy(dtype=float)
        peak = max(np.abs(ref).max(), 1e-300)
        assert np.abs(new - ref).max() <= 1e-7 * peak, f"{col} moved by {np.abs(new - ref).max() / peak:.2e} of its peak"
