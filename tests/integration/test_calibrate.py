"""Calibration recovers a known parameter and reports what it cannot match."""

import json

import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app
from kneedyn.errors import InputError
from kneedyn.studies.calibrate import CalibrationSpec, calibrate


def spec(targets, params=None):
    return CalibrationSpec.model_validate({
        "calibration": {"name": "t", "n_starts": 4, "n_local": 1},
        "solver": {"t_end": 0.1, "stop_flexion_deg": None},
        "parameters": params or {"tibia.mass": {"bounds": [1.5, 4.0]}},
        "targets": targets,
    })


def test_recovers_a_known_tibial_mass():
    """Flexion at 0.1 s under a 60 N pulse, computed with M = 2.8 kg: the fit finds 2.8 kg."""
    truth = kneedyn.load_preset("moeinzadeh1983").replace(tibia=kneedyn.Tibia(2.8, 0.035))
    target = kneedyn.simulate(truth, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.1, stop_flexion_deg=None).summary()
    res = calibrate(spec([{"output": "end_flexion", "value": target["end_flexion"], "scale": 0.01}]))
    assert res["parameters"]["tibia.mass"]["fitted"] == pytest.approx(2.8, abs=2e-3)
    assert abs(res["targets"][0]["residual_scaled"]) < 0.1  # within 0.001 deg


def test_bad_calibration_inputs():
    with pytest.raises(InputError, match="targets.0.output: unknown output 'peak_F_XX'"):
        calibrate(spec([{"output": "peak_F_XX", "value": 1.0}]))
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="lower < upper"):  # refused where the file is read (load_calibration: InputError)
        calibrate(spec([{"output": "end_flexion", "value": 1.0}], {"tibia.mass": {"bounds": [3.0, 2.0]}}))


def test_cli_calibrate_json(tmp_path):
    f = tmp_path / "cal.toml"
    f.write_text("""
[calibration]
name = "cli"
n_starts = 2
n_local = 1
max_evaluations = 20
[solver]
t_end = 0.05
stop_flexion_deg = -6.0
[parameters]
"tibia.inertia" = { bounds = [0.02, 0.06] }
[[targets]]
output = "end_flexion"
value = 50.0
""")
    res = CliRunner().invoke(app, ["calibrate", str(f), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    # the fit improves on its start, and its reported output is what the fitted model gives
    import dataclasses

    import kneedyn

    base = kneedyn.load_preset("moeinzadeh1983")

    def end_flexion(inertia):
        m = base.replace(tibia=dataclasses.replace(base.tibia, inertia=inertia))
        return kneedyn.simulate(m, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.05).summary()["end_flexion"]

    par, target = out["parameters"]["tibia.inertia"], out["targets"][0]
    assert abs(target["fitted"] - 50.0) <= abs(end_flexion(par["start"]) - 50.0)
    assert target["fitted"] == pytest.approx(end_flexion(par["fitted"]), rel=1e-12)
    bad = tmp_path / "bad.toml"
    bad.write_text(f.read_text().replace("n_starts", "n_startz"))
    res = CliRunner().invoke(app, ["calibrate", str(bad)])
    assert res.exit_code == 2 and "n_startz" in res.output
