"""Hardening, round 3 (issue 29): each class of the hostile trial, by its one-line reproduction.

The generated cases over the same surfaces are in ``test_fuzz.py``; the file pairs in
``test_files.py``. Every refusal here is one sentence naming the input, exit code 2, no traceback.
"""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app


def _cli(*args):
    r = CliRunner().invoke(app, [str(a) for a in args])
    assert "Traceback" not in r.output, r.output
    return r


# ------------------------------------------------------------------ crashes: indices into compiled tables

@pytest.mark.parametrize("body", [1, 5, -1])
def test_a_load_on_a_body_the_model_does_not_have_is_refused_before_the_kernel(paper_model, body):
    ld = kneedyn.BodyLoad("x", kneedyn.RectangularPulse(10.0, 0.01), body=body)
    with pytest.raises(kneedyn.InputError, match=r"loads\.x\.body: load 'x' acts on body"):
        kneedyn.simulate(paper_model, loads=[ld], t_end=0.001)


def test_a_loads_file_with_a_patella_load_on_a_model_without_one(tmp_path):
    f = tmp_path / "L.toml"
    f.write_text('[[loads]]\nname = "push"\nbody = "patella"\nkind = "force"\nshape = "rect"\n'
                 'amplitude = { value = 10.0, unit = "N" }\nduration = { value = 0.01, unit = "s" }\n')
    r = _cli("run", "--loads", f, "--t-end", "0.001")
    assert r.exit_code == 2 and "loads.push.body" in r.output and "tibia" in r.output, r.output


@pytest.mark.parametrize("bad", [{"body": 1.0}, {"body": True}, {"body": "0"}, {"direction": None}, {"kind": 9}])
def test_body_load_arguments_of_the_wrong_type(bad):
    with pytest.raises(kneedyn.InputError, match=r"^loads\.x"):
        kneedyn.BodyLoad("x", kneedyn.RectangularPulse(10.0, 0.01), **bad)


# ------------------------------------------------------------------ silently wrong: keys a law ignores

@pytest.mark.parametrize("law,key,value", [
    ("rigid", "restitution", 1.5), ("rigid", "dissipation", 5.0), ("rigid", "exponent", -1.0),
    ("rigid-unilateral", "exponent", 1.5), ("elastic-foundation", "exponent", 2.0), ("hertz", "restitution", 0.5),
])
def test_a_contact_key_the_law_ignores_is_refused(law, key, value):
    from kneedyn.model.contact import TibiofemoralContact

    base = {"rigid-unilateral": {"restitution": 0.0}, "hertz": {"stiffness": 1e9},
            "elastic-foundation": {"modulus": 5e6, "poisson": 0.45, "thickness": 3e-3, "width": 0.03}}.get(law, {})
    with pytest.raises(kneedyn.InputError, match=rf"contact\.{key}: a {law} contact has no {key}"):
        TibiofemoralContact(law, **{**base, key: value})


def test_a_model_file_with_an_ignored_contact_key_names_it(tmp_path):
    from kneedyn.presets import preset_path

    text = preset_path("moeinzadeh1983").read_text() + '\n[contact]\nlaw = "rigid"\nexponent = -1.0\n'
    f = tmp_path / "m.toml"
    f.write_text(text)
    r = _cli("run", "--model", f, "--t-end", "0.001")
    assert r.exit_code == 2 and "contact.exponent" in r.output, r.output


# ------------------------------------------------------------------ silently wrong: names that collide

@pytest.mark.parametrize("name", ["flexion", "N", "F_AC", "time", "KE"])
def test_a_load_named_like_a_column_is_refused(paper_model, name):
    ld = kneedyn.BodyLoad(name, kneedyn.RectangularPulse(10.0, 0.01))
    with pytest.raises(kneedyn.InputError, match=f"two result columns would be named '{name}'"):
        kneedyn.simulate(paper_model, loads=[ld], t_end=0.001)


@pytest.mark.parametrize("name", ["F#1", "a,b", "x\ny", "", "1x"])
def test_a_name_a_csv_cannot_hold_is_refused(name):
    with pytest.raises(kneedyn.InputError, match="must start with a letter"):
        kneedyn.BodyLoad(name, kneedyn.RectangularPulse(10.0, 0.01))


def test_a_bundle_named_like_the_paper_load_and_a_ligament_named_pt(paper_model):
    import dataclasses

    lig = dataclasses.replace(paper_model.ligaments[0], bundle="ext")
    with pytest.raises(kneedyn.InputError, match="F_ext"):
        kneedyn.simulate(paper_model.replace(ligaments=(lig, *paper_model.ligaments[1:])), t_end=0.001)
    knee = kneedyn.load_preset("knee-with-patella")
    pt = dataclasses.replace(knee.ligaments[0], name="PT")
    with pytest.raises(kneedyn.InputError, match="F_PT"):
        kneedyn.simulate(knee.replace(ligaments=(pt, *knee.ligaments[1:])), t_end=0.001)


# ------------------------------------------------------------------ silently wrong: options without effect

@pytest.mark.parametrize("args,option", [
    (["--quadriceps-duration", "-5"], "--quadriceps-duration"), (["--quadriceps-pulse", "rect"], "--quadriceps-pulse"),
    (["--moment-duration", "-3"], "--moment-duration"), (["--pulse", "none", "--amplitude", "500"], "--pulse none"),
    (["--pulse", "table", "--amplitude", "999", "--duration", "-1"], "--pulse table"),
])
def test_an_option_that_would_do_nothing_is_refused(args, option):
    r = _cli("run", "--t-end", "0.001", *args)
    assert r.exit_code == 2 and option in r.output, r.output


@pytest.mark.parametrize("cmd,option,text,words", [
    ("kick", "--amplitudes", "", "at least one"), ("kick", "--amplitudes", "0", "> 0"),
    ("kick", "--durations", ",", "at least one"), ("quasi-static", "--flexion", "0:1e12:1e-6", "at most"),
])
def test_list_options_are_bounded_and_never_empty(tmp_path, cmd, option, text, words):
    r = _cli(cmd, option, text, "--out", tmp_path / "t.csv")
    assert r.exit_code == 2 and option in r.output and words in r.output, r.output
    assert not (tmp_path / "t.csv").exists()


def test_the_quadriceps_amplitude_is_named_as_itself():
    r = _cli("run", "--preset", "knee-with-patella", "--quadriceps-amplitude", "nan", "--t-end", "0.001")
    assert r.exit_code == 2 and "--quadriceps-amplitude" in r.output, r.output


def test_a_calibration_start_outside_its_bounds_and_a_nan_target(tmp_path):
    from kneedyn.studies.calibrate import load_calibration

    body = ('[calibration]\nname = "c"\n[parameters]\n"tibia.mass" = { bounds = [1.0, 2.0], start = 5.0 }\n'
            '[[targets]]\noutput = "peak_N"\nvalue = {v}\n')
    f = tmp_path / "c.toml"
    f.write_text(body.replace("{v}", "100.0"))
    with pytest.raises(kneedyn.InputError, match="outside its bounds"):
        load_calibration(f)
    f.write_text(body.replace("start = 5.0", "start = 1.5").replace("{v}", "nan"))
    with pytest.raises(kneedyn.InputError, match="targets"):
        load_calibration(f)


def test_a_study_name_cannot_leave_the_output_folder(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[study]\nname = "../../escape"\n[parameters]\n"tibia.mass" = { values = [3.0] }\n')
    r = _cli("sweep", f)
    assert r.exit_code == 2 and "study.name" in r.output, r.output
    assert not (tmp_path.parent.parent / "sweep-escape").exists()


def test_a_design_too_large_for_memory_is_refused_before_it_is_drawn(tmp_path):
    f = tmp_path / "s.toml"
    grid = "\n".join(f'"ligaments.{n}.stiffness" = {{ values = {list(range(1, 31))} }}' for n in ("AC", "PC", "LC", "MC"))
    f.write_text(f'[study]\nname = "big"\n[parameters]\n{grid}\n"tibia.mass" = {{ values = {list(range(1, 31))} }}\n')
    r = _cli("sweep", f, "--out", tmp_path / "out")
    assert r.exit_code == 2 and "24,300,000 runs" in r.output, r.output


def test_the_mot_header_holds_any_model_name(tmp_path, paper_model):
    res = kneedyn.simulate(paper_model.replace(name="two\nlines"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.002)
    f = res.save(tmp_path / "m.mot")
    lines = f.read_text().splitlines()
    assert lines[0] == "kneedyn_two_lines" and lines[1] == "version=1"


# ------------------------------------------------------------------ silently wrong: the energy audit

def test_the_energy_audit_closes_on_the_paper_case_and_warns_when_energy_is_made(paper_model):
    res = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.6, stop_at_turning_point=True)
    audit = res.metadata["energy_audit"]
    assert audit["balance_error"] < 1e-4 and not audit["warnings"]  # measured 4.9e-6 (docs/model.md)
    from kneedyn.model.contact import TibiofemoralContact

    stiff = paper_model.replace(contact=TibiofemoralContact("hertz", stiffness=1e30))
    bad = kneedyn.simulate(stiff, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.1, throw=False)
    a = bad.metadata["energy_audit"]
    assert a["balance_error"] > a["tolerance"]
    assert any("energy balance does not close" in w for w in bad.metadata["warnings"])


def test_contact_force_noise_at_a_tiny_step_is_reported(paper_model):
    res = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=1e-4, dt=1e-7, throw=False)
    audit = res.metadata["energy_audit"]
    n = res.table["N"].to_numpy()
    measured = np.abs(n[1:-1] - 0.5 * (n[:-2] + n[2:])).max() / np.abs(n).max()
    assert audit["ripple"]["N"] == pytest.approx(measured)
    if measured > audit["ripple_tolerance"]:
        assert any("alternates from step to step" in w for w in res.metadata["warnings"])


# ------------------------------------------------------------------ tracebacks: wrong types through the API

@pytest.mark.parametrize("call", [
    lambda m: kneedyn.simulate(m, dt="1e-4"),
    lambda m: kneedyn.simulate(m, t_end=None),
    lambda m: kneedyn.simulate(m, unilateral="yes"),
    lambda m: kneedyn.RectangularPulse("60", 0.05),
    lambda m: kneedyn.ExpSinePulse(60.0, None),
    lambda m: m.replace(colour="red"),
    lambda m: kneedyn.read_result(123),
    lambda m: kneedyn.read_result("missing.csv"),
])
def test_a_wrong_type_through_the_api_is_an_input_error(paper_model, call):
    with pytest.raises(kneedyn.InputError):
        call(paper_model)


def test_a_contact_law_given_by_its_key():
    from kneedyn.model.contact import ContactLaw, TibiofemoralContact

    assert TibiofemoralContact("hertz", stiffness=1e9).law == ContactLaw.HERTZ
    with pytest.raises(kneedyn.InputError, match="contact.stiffness"):
        TibiofemoralContact("hertz")
    with pytest.raises(kneedyn.InputError, match="contact.law"):
        TibiofemoralContact("glue")


@pytest.mark.parametrize("kind", ["pulse", "points", "loads"])
def test_non_utf8_input_files(tmp_path, kind):
    f = tmp_path / ("in.toml" if kind == "loads" else "in.csv")
    f.write_bytes("t,v\n0,1\n0.01,caf\xe9\n".encode("latin-1"))
    args = {"pulse": ["run", "--pulse", "table", "--pulse-file", f], "points": ["fit-profile", f],
            "loads": ["run", "--loads", f]}[kind]
    r = _cli(*args)
    assert r.exit_code == 2 and "UTF-8" in r.output, r.output


def test_a_utf8_bom_is_read(tmp_path):
    from kneedyn.presets import preset_path

    f = tmp_path / "m.toml"
    f.write_bytes(b"\xef\xbb\xbf" + preset_path("moeinzadeh1983").read_bytes())
    assert kneedyn.load_model(f).name


def test_a_mot_or_a_directory_given_to_read_result(tmp_path):
    (tmp_path / "a.mot").write_text("x")
    with pytest.raises(kneedyn.InputError, match="a .mot is for OpenSim"):
        kneedyn.read_result(tmp_path / "a.mot")
    with pytest.raises(kneedyn.InputError, match="directory"):
        kneedyn.read_result(tmp_path)


@pytest.mark.parametrize("content", ["", "{", "[1, 2]", '{"study": {}}'])
def test_a_damaged_study_json(tmp_path, content):
    (tmp_path / "study.json").write_text(content)
    r = _cli("sensitivity", tmp_path)
    assert r.exit_code == 2 and "study.json" in r.output, r.output


def test_animate_on_a_quasi_static_table_and_too_many_frames(tmp_path, paper_model):
    r = _cli("quasi-static", "--flexion", "20,10", "--out", tmp_path / "q.csv")
    assert r.exit_code == 0, r.output
    r = _cli("animate", tmp_path / "q.csv", "--out", tmp_path / "a.gif")
    assert r.exit_code == 2 and "not the table of a run" in r.output, r.output
    res = kneedyn.simulate(paper_model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.01)
    res.save(tmp_path / "r.csv")
    r = _cli("animate", tmp_path / "r.csv", "--fps", "100000", "--slow-motion", "1e6", "--out", tmp_path / "a.gif")
    assert r.exit_code == 2 and "frames" in r.output and not (tmp_path / "a.gif").exists(), r.output


def test_an_unexpected_error_is_one_sentence_and_exit_3(monkeypatch):
    import kneedyn.presets as presets

    def broken(*a, **k):
        raise RuntimeError("something nobody foresaw")

    monkeypatch.setattr(presets, "load_preset", broken)
    r = _cli("run", "--t-end", "0.001")
    assert r.exit_code == 3 and "unexpected RuntimeError: something nobody foresaw" in r.output and "--debug" in r.output
    import os

    try:
        r = CliRunner().invoke(app, ["--debug", "run", "--t-end", "0.001"])
    finally:
        os.environ.pop("KNEEDYN_DEBUG", None)  # --debug sets it for the process; later tests expect the net
    assert isinstance(r.exception, RuntimeError)  # --debug lets the traceback through


# ------------------------------------------------------------------ hangs

@pytest.mark.parametrize("tol", ["1e-30", "1e-20", "1e-11"])
def test_a_tolerance_below_the_newton_floor_is_refused(tol):
    r = _cli("run", "--adaptive", "--tol", tol, "--t-end", "0.01")
    assert r.exit_code == 2 and "--tol" not in r.output.split("error:")[0] and "floor" in r.output, r.output


def test_a_long_adaptive_run_allocates_by_its_steps_not_its_end_time(paper_model):
    res = kneedyn.simulate(paper_model, t_end=1e6, adaptive=True, throw=False)  # no load: the knee at rest
    assert res.metadata["status"] in ("END_TIME", "ROW_LIMIT", "FEMUR_DOMAIN", "TIBIA_DOMAIN")
    assert len(res.table) < 10_000_000


# ------------------------------------------------------------------ files: an output that is an input

def test_the_output_may_not_overwrite_an_input(tmp_path):
    p = tmp_path / "p.csv"
    p.write_text("t,F\n0,0\n0.01,50\n0.02,0\n")
    before = p.read_text()
    r = _cli("run", "--pulse", "table", "--pulse-file", p, "--out", p, "--t-end", "0.001")
    assert r.exit_code == 2 and "would overwrite the input file" in r.output, r.output
    assert p.read_text() == before


@pytest.mark.parametrize("cmd", ["paper", "sweep"])
def test_a_file_given_as_an_output_directory(tmp_path, cmd):
    f = tmp_path / "out"
    f.write_text("keep")
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "s"\n[parameters]\n"tibia.mass" = { values = [3.0] }\n')
    args = ["paper", "--out", f] if cmd == "paper" else ["sweep", study, "--out", f]
    r = _cli(*args)
    assert r.exit_code == 2 and "is a file" in r.output, r.output
    assert f.read_text() == "keep"


def test_the_energy_audit_warns_on_a_nearly_incompressible_layer(paper_model):
    """The trial's elastic foundation with nu = 0.4999999: 9.9 J of kinetic energy from 1.58 J of
    work, exit 0, under a warning that spoke of a 2.4 % period error."""
    from kneedyn.model.contact import TibiofemoralContact

    layer = TibiofemoralContact("elastic-foundation", modulus=5e6, poisson=0.4999999, thickness=3e-3, width=0.03)
    r = kneedyn.simulate(paper_model.replace(contact=layer), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.3,
                         throw=False)
    assert r.metadata["energy_audit"]["balance_error"] > 0.5  # measured 1.0
    assert any("energy balance does not close" in w for w in r.metadata["warnings"])
