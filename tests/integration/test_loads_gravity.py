"""Gravity, combined force and moment, and loads anywhere: Newmark against the independent
reference (which shares only the applied-force elements), to the verify tolerance 0.005 deg."""

from __future__ import annotations

import numpy as np
import pytest

import kneedyn
from kneedyn.model.loads import BodyLoadKind
from kneedyn.solve.reference import simulate_reference

LOADS = (
    kneedyn.BodyLoad("F_tub", kneedyn.RectangularPulse(30.0, 0.05), point=(0.02, 0.17)),
    kneedyn.BodyLoad("F_line", kneedyn.ExpSinePulse(40.0, 0.1), BodyLoadKind.LINE, point=(0.02, 0.17), femur=(0.08, 0.06)),
)


def _compare(model, t_end=0.25, **kw):
    res = kneedyn.simulate(model, t_end=t_end, stop_flexion_deg=None, **kw)
    ref = simulate_reference(model, t_eval=res.table["time"].to_numpy(), **kw)
    d = np.abs(res.table["flexion"] - ref.table["flexion"]).max()
    span = np.ptp(res.table["flexion"])
    return d, span, res


@pytest.mark.parametrize("g", [(0.0, -9.81), (-9.81, 0.0), (6.9, -6.9)])
def test_gravity_without_a_pulse_agrees_with_the_reference(paper_model, g):
    d, span, res = _compare(paper_model.replace(gravity=g))
    assert span > 0.5  # gravity moves the knee
    assert d <= 0.005
    t = res.table
    assert np.abs(t["W_ext"]).max() == 0.0  # no external load: gravity is potential energy
    assert np.abs(t["KE"] + t["U_lig"] + t["U_grav"]).max() <= 1e-4 * np.abs(t["U_grav"]).max()


def test_combined_force_and_moment_agree_with_the_reference(paper_model):
    d, span, res = _compare(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), moment=kneedyn.RectangularPulse(3.0, 0.05))
    assert span > 5 and d <= 0.005
    assert res.table["M_ext"].max() == 3.0


def test_loads_anywhere_agree_with_the_reference(paper_model):
    d, span, res = _compare(paper_model, loads=LOADS)
    assert span > 1 and d <= 0.005
    assert {"F_tub", "F_line"} <= set(res.table.columns)


@pytest.mark.parametrize("outside", ["zero", "hold"])
def test_a_load_table_with_non_zero_ends_agrees_with_the_reference(paper_model, outside):
    """A table that starts at 20 N at t = 0.01 s and ends at 40 N at 0.04 s: with ``outside =
    "zero"`` both ends are jumps the stepper must land on (the last step's impulse is otherwise
    wrong by O(dt)); with ``"hold"`` the 40 N stays."""
    table = kneedyn.TabulatedLoad((0.01, 0.025, 0.04), (20.0, 80.0, 40.0), outside=outside)
    d, span, res = _compare(paper_model, force=table, t_end=0.15)
    assert span > 2 and d <= 0.005
    f = res.table.set_index("time")["F_ext"]
    # on a jump the column shows the mean of the one-sided limits, as for a rectangular pulse
    assert f.loc[0.005] == (0.0 if outside == "zero" else 20.0) and f.loc[0.0325] == pytest.approx(60.0)
    assert f.loc[0.01] == (10.0 if outside == "zero" else 20.0)
    assert f.loc[0.1] == (0.0 if outside == "zero" else 40.0)
    assert res.metadata["loads"]["force"]["outside"] == outside


def test_damped_blankevoort_preset_agrees_with_the_reference():
    model = kneedyn.load_preset("moeinzadeh1983-blankevoort")
    d, span, res = _compare(model, force=kneedyn.ExpSinePulse(60.0, 0.05), t_end=0.3)
    assert span > 5 and d <= 0.005
    assert res.table["E_damp"].iloc[-1] > 0.0 and (np.diff(res.table["E_damp"]) >= 0).all()


def test_cli_combined_force_and_moment_and_loads_file(tmp_path):
    from typer.testing import CliRunner

    from kneedyn.cli import app

    loads = tmp_path / "loads.toml"
    loads.write_text('[[loads]]\nname = "F_line"\nkind = "line"\nshape = "rect"\namplitude = 40.0\nduration = 0.05\n'
                     'tibia = [0.02, 0.17]\nfemur = [0.08, 0.06]\n')
    out = tmp_path / "run.parquet"
    r = CliRunner().invoke(app, ["run", "--moment-amplitude", "3", "--moment-duration", "0.05", "--loads", str(loads),
                                 "--t-end", "0.2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    t = kneedyn.read_result(out).table
    assert t["M_ext"].max() == 3.0 and t["F_line"].max() == 40.0
    bad = tmp_path / "bad.toml"
    bad.write_text('[[loads]]\nkind = "moment"\nshape = "rect"\namplitude = 1.0\nduration = 0.05\npoint = [0, 0]\n')
    r = CliRunner().invoke(app, ["run", "--loads", str(bad)])
    assert r.exit_code == 2 and "point is not a key of a moment load" in r.output


def test_fibre_bundle_is_the_sum_of_its_fibres(paper_model):
    """AC as two fibres (half the stiffness each, attachments 2 mm apart): F_AC = F_ACa + F_ACp."""
    import dataclasses

    ligs = []
    for lig in paper_model.ligaments:
        if lig.name != "AC":
            ligs.append(lig)
            continue
        for suffix, dx in (("a", -0.001), ("p", 0.001)):
            ligs.append(dataclasses.replace(lig, name=f"AC{suffix}", stiffness=lig.stiffness / 2, bundle="AC",
                                            tibia=(lig.tibia[0] + dx, lig.tibia[1])))
    res = kneedyn.simulate(paper_model.replace(ligaments=tuple(ligs)), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.2)
    t = res.table
    np.testing.assert_allclose(t["F_AC"], t["F_ACa"] + t["F_ACp"], rtol=0, atol=1e-12)
    assert t["F_AC"].max() > 100.0
    with pytest.raises(kneedyn.InputError, match="collide"):
        paper_model.replace(ligaments=tuple(dataclasses.replace(lig, bundle="AC") if lig.name == "PC" else lig
                                            for lig in paper_model.ligaments))
