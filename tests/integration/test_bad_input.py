"""Bad or edge input: one plain sentence naming the field, exit code 2, no traceback (issue 13)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app


@pytest.mark.parametrize("args,field", [
    (["run", "--stop-flexion", "100"], "stop_flexion"),
    (["run", "--dt", "0.03", "--t-end", "0.1"], "t_end"),
    (["run", "--dt", "inf"], "finite"),
    (["run", "--preset", ""], "--preset"),
    (["run", "--pulse", "rect", "--pulse-file", "x.csv"], "--pulse-file"),
    (["run", "--pulse-outside", "hold"], "--pulse-outside"),
    (["run", "--model", "."], "directory"),
])
def test_cli_refuses_with_one_sentence(args, field):
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2, r.output
    assert field in r.output and "Traceback" not in r.output


def test_a_latin1_or_binary_model_file(tmp_path):
    for data in ("name = \"caf\xe9\"\n".encode("latin-1"), bytes(range(256))):
        f = tmp_path / "m.toml"
        f.write_bytes(data)
        r = CliRunner().invoke(app, ["run", "--model", str(f)])
        assert r.exit_code == 2 and "UTF-8" in r.output, r.output


def test_an_empty_ligaments_table(tmp_path):
    import tomllib

    from kneedyn.presets import model_from_dict, preset_path

    d = tomllib.loads(preset_path("moeinzadeh1983").read_text())
    d["ligaments"] = {}
    with pytest.raises(kneedyn.InputError, match="no ligaments"):
        model_from_dict(d)


def test_python_api_names_the_argument():
    with pytest.raises(kneedyn.InputError, match="model"):
        kneedyn.simulate(None)
    with pytest.raises(kneedyn.InputError, match="force"):
        kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force="rect")


def test_help_keeps_the_units():
    r = CliRunner().invoke(app, ["run", "--help"])
    assert "[s]" in r.output and "[N]" in r.output


@pytest.mark.parametrize("design,params,field", [
    ({"method": "grid"}, {"tibia.mass": {"values": []}}, "parameters.tibia.mass.values"),
    ({"method": "sobol", "n": 0}, {"tibia.mass": {"bounds": [2.0, 2.4]}}, "design.n"),
])
def test_a_study_without_runs_is_refused(design, params, field):
    from kneedyn.studies.study import Study

    with pytest.raises(kneedyn.InputError, match=field):
        Study.from_dict({"study": {"name": "empty"}, "design": design, "parameters": params})


@pytest.mark.parametrize("dt", [3e-6, 1e-6])
def test_small_steps_converge_and_messages_locate_the_step(paper_model, dt):
    """The paper case at dt far below the paper's: the Newton floor of the contact force follows
    the round-off of the inertia term (it failed at step 392 for dt = 3e-6 with a fixed floor)."""
    res = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=round(0.004 / dt) * dt, dt=dt)
    assert res.status == kneedyn.Status.END_TIME
    import re

    shown = float(re.search(r"t = ([0-9.]+) s", res.message).group(1))
    assert abs(shown - res.table["time"].iloc[-1]) < dt / 2  # the message tells this step from its neighbours


def test_sweep_scheduler_address_and_output_formats(tmp_path):
    r = CliRunner().invoke(app, ["sweep", "examples/sobol_attachments.toml", "--scheduler", "notaurl"])
    assert r.exit_code == 2 and "--scheduler" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["sensitivity", str(tmp_path), "--plot", str(tmp_path / "s.xyz")])
    assert r.exit_code == 2 and "--plot" in r.output
    res = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.02)
    res.save(tmp_path / "run.parquet")
    r = CliRunner().invoke(app, ["animate", str(tmp_path / "run.parquet"), "--out", str(tmp_path / "k.gif"),
                                 "--snapshot", str(tmp_path / "snap.xyz")])
    assert r.exit_code == 2 and "--snapshot" in r.output and not (tmp_path / "k.gif").exists()


def test_a_truncated_sweep_part_is_named(tmp_path):
    import pandas as pd

    from kneedyn.studies.sweep import read_runs

    (tmp_path / "runs").mkdir()
    good = tmp_path / "runs" / "part-000000.parquet"
    pd.DataFrame({"run_id": [0, 1], "y": [1.0, 2.0]}).to_parquet(good)
    bad = tmp_path / "runs" / "part-000001.parquet"
    bad.write_bytes(good.read_bytes()[:40])
    with pytest.raises(kneedyn.InputError, match="part-000001.parquet"):
        read_runs(tmp_path)
