import tomllib

import pytest

import kneedyn
from kneedyn.errors import InputError
from kneedyn.presets import model_from_dict, preset_path

from ..conftest import ALL_PRESETS


def paper_dict():
    return tomllib.loads(preset_path("moeinzadeh1983").read_text())


@pytest.mark.parametrize("name", ALL_PRESETS)
def test_every_preset_loads_and_runs(name):
    model = kneedyn.load_preset(name)
    r = kneedyn.simulate(model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.02)
    assert r.ok and len(r.table) == r.metadata["solver"]["steps_requested"] + 1 == round(0.02 / r.metadata["solver"]["dt_s"]) + 1


def test_every_value_of_the_paper_preset_has_a_status_and_source():
    model = kneedyn.load_preset("moeinzadeh1983")
    assert len(model.provenance) >= 8 + 4 * 4
    for path, prov in model.provenance.items():
        assert prov["status"] in {"transcribed", "reading", "reconstructed", "assumed"}, path
        assert len(prov["source"]) > 5, path
    assert model.provenance["tibia.mass"]["status"] == "reconstructed"
    assert model.provenance["ligaments.AC.stiffness"]["status"] == "transcribed"


def test_paper_values(paper_model):
    assert paper_model.tibia.mass == 2.2
    assert paper_model.ligament("AC").stiffness == 30e6
    assert paper_model.ligament("AC").femur == (-0.032, 0.019)
    assert paper_model.femur_profile.coefficients[2] == -6.889185


def test_unknown_preset():
    with pytest.raises(InputError, match="unknown preset 'nope'"):
        kneedyn.load_preset("nope")


@pytest.mark.parametrize("edit,match", [
    (lambda d: d["tibia"].pop("mass"), r"tibia\.mass: this required field is missing"),
    (lambda d: d["tibia"].update(mas=1.0), r"tibia\.mas: unknown field"),
    (lambda d: d["tibia"].update(mass={"value": "2.2"}), r"tibia\.mass: input should be a valid number"),
    (lambda d: d["tibia"].update(mass=-2.2), r"tibia\.mass: mass must be a positive number"),
    (lambda d: d["ligaments"]["AC"].update(stiffness=-1.0), r"ligaments\.AC\.stiffness: a quadratic ligament needs a stiffness K > 0 N/m\^2"),
    (lambda d: d["ligaments"]["AC"]["stiffness"].update(unit="N/mm^2"), r"ligaments\.AC\.stiffness: unit 'N/mm\^2' is not accepted"),
    (lambda d: d["ligaments"]["AC"].update(tibia=[0.1]), r"ligaments\.AC\.tibia"),
    (lambda d: d["start"].update(femur_x=0.2), r"start\.femur_x: .* outside the femoral profile's domain"),
    (lambda d: d["tibia_profile"]["coefficients"].update(value=[0.2, -1.5, 30.0]), r"start: the profiles cannot touch"),
    (lambda d: d["femur_profile"]["coefficients"].update(value=[0.04]), r"femur_profile\.coefficients: a profile needs degree >= 1"),
])
def test_bad_model_files_name_the_field(edit, match):
    d = paper_dict()
    edit(d)
    with pytest.raises(InputError, match=match):
        model_from_dict(d)


def test_model_is_frozen_and_replace_leaves_the_original(paper_model):
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        paper_model.tibia.mass = 3.0
    heavier = paper_model.replace(tibia=kneedyn.Tibia(3.4, 0.05))
    assert heavier.tibia.mass == 3.4 and paper_model.tibia.mass == 2.2


def test_any_number_of_ligaments(paper_model):
    two = paper_model.replace(ligaments=paper_model.ligaments[2:])
    r = kneedyn.simulate(two, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.05)
    assert [c for c in r.table.columns if c.startswith("F_")] == ["F_ext", "F_AC", "F_PC"]


@pytest.mark.parametrize("name", ALL_PRESETS)
def test_every_value_of_every_preset_has_a_status_and_source(name):
    model = kneedyn.load_preset(name)
    for path, prov in model.provenance.items():
        assert prov["status"] in {"transcribed", "reading", "reconstructed", "assumed"}, path
        assert len(prov["source"]) > 5, path


@pytest.mark.parametrize("change,field", [
    ({"transition_strain": 0.06}, "transition_strain is not a key of the quadratic law"),
    ({"law": "blankevoort1991", "prestrain": 0.0}, "prestrain is not a key of the blankevoort1991 law"),
    ({"law": "blankevoort1991", "stiffness": {"value": 5000.0, "unit": "N/m^2"}}, "give the value in N"),
    ({"law": "blankevoort1991", "stiffness": 5000.0, "reference_strain": 0.0, "slack_length": 0.03}, "give one of"),
    ({"law": "blankevoort9"}, "ligaments.AC.law"),
])
def test_ligament_keys_are_validated_per_law(change, field):
    d = paper_dict()
    d["ligaments"]["AC"].pop("prestrain")
    d["ligaments"]["AC"].update(change)
    with pytest.raises(InputError, match=field):
        model_from_dict(d)


def test_gravity_and_loads_tables_in_a_model_file():
    d = paper_dict()
    d["gravity"] = {"acceleration": {"value": [0.0, -9.81], "unit": "m/s^2", "status": "assumed", "source": "upright"}}
    d["loads"] = [{"name": "F_line", "kind": "line", "shape": "rect", "amplitude": 20.0, "duration": 0.05,
                   "tibia": [0.02, 0.17], "femur": [0.08, 0.06]},
                  {"kind": "moment", "shape": "expsine", "amplitude": 2.0, "duration": 0.1}]
    model = model_from_dict(d)
    assert model.gravity == (0.0, -9.81) and [ld.name for ld in model.loads] == ["F_line", "load1"]
    t = kneedyn.simulate(model, t_end=0.02).table
    assert {"F_line", "load1", "U_grav"} <= set(t.columns)
    d["loads"][1]["direction"] = [1.0, 0.0]
    with pytest.raises(InputError, match="direction is not a key of a moment load"):
        model_from_dict(d)


def test_the_cli_pulse_shapes_are_the_registry():
    from kneedyn.cli import PulseShape
    from kneedyn.model.loads import SHAPES

    assert {p.value for p in PulseShape} == set(SHAPES)
