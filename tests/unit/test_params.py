"""One declaration per parameter (issue 30): every place that names a law's parameters follows
the law's declaration (``LigamentLaw.parameters``, ``ContactLaw.parameters``), and a test here
fails when one of them drifts from it."""

from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pytest

import kneedyn
from kneedyn.errors import InputError
from kneedyn.model import contact as contact_mod
from kneedyn.model import ligaments as lig_mod
from kneedyn.model.contact import ContactLaw, TibiofemoralContact
from kneedyn.model.ligaments import Ligament, LigamentLaw
from kneedyn.model.params import Param
from kneedyn.presets import available_presets, model_from_dict, preset_path
from kneedyn.studies.parameters import base_value, parameter_paths, parameter_unit, with_values
from kneedyn.tables import read_toml


def paper_dict():
    return read_toml(preset_path("moeinzadeh1983"), "model")


def inside(p: Param) -> float:
    """A value within the bounds that is not the default (a value the round trip must keep)."""
    lo = p.lower if p.lower is not None else 0.0
    if p.upper is not None:
        return 0.5 * (lo + p.upper) if p.default != 0.5 * (lo + p.upper) else 0.25 * lo + 0.75 * p.upper
    return lo + 0.4 if p.default != lo + 0.4 else lo + 0.7


def outside(p: Param) -> float:
    return p.lower - 1.0 if p.lower is not None else p.upper + 1.0


LIGAMENT_CASES = [(law, p) for law in LigamentLaw for p in (*law.parameters, *law.references)]
CONTACT_CASES = [(law, p) for law in ContactLaw for p in law.parameters]


def _valid_contact(law: ContactLaw, **change) -> TibiofemoralContact:
    """A contact of ``law`` with each required parameter at a value inside its bounds."""
    kw = {p.name: inside(p) for p in law.parameters if p.required}
    if law in (ContactLaw.ELASTIC_FOUNDATION, ContactLaw.ELASTIC_FOUNDATION_LOG):
        kw.update(modulus=5e6, thickness=0.003, width=0.04)
    kw.update(change)
    return TibiofemoralContact(law, **kw)


def _lig(law: LigamentLaw, **change) -> Ligament:
    kw = {"stiffness": 30e6 if law == LigamentLaw.QUADRATIC else 5000.0, **change}
    return Ligament("AC", tibia=(0.035, 0.213), femur=(-0.032, 0.019), law=law, **kw)


def _with_ac(model, lig):
    return model.replace(ligaments=tuple(lig if l.name == "AC" else l for l in model.ligaments))


def test_the_declarations_are_consistent():
    """Slots unique and inside the row; the contact slots are the named PAR_* constants."""
    for law in LigamentLaw:
        slots = [p.slot for p in law.parameters if p.slot is not None]
        assert len(slots) == len(set(slots)) and all(0 <= s < lig_mod.N_LAW_PARAMS for s in slots), law
        assert all(p.slot is None for p in law.references), law
    for law in ContactLaw:
        slots = [p.slot for p in law.parameters if p.slot is not None]
        assert len(slots) == len(set(slots)) and all(0 <= s < contact_mod.N_CONTACT_PARAMS for s in slots), law
    named = {"stiffness": contact_mod.PAR_STIFFNESS, "exponent": contact_mod.PAR_EXPONENT,
             "dissipation": contact_mod.PAR_DISSIPATION, "thickness": contact_mod.PAR_THICKNESS}
    for law, p in CONTACT_CASES:
        if p.name in named:
            assert p.slot == named[p.name], (law, p.name)
    assert ContactLaw.RIGID_UNILATERAL.parameters[0].slot == contact_mod.PAR_RESTITUTION
    assert TibiofemoralContact.PARAMETERS == {law: tuple(p.name for p in law.parameters) for law in ContactLaw}


@pytest.mark.parametrize("law,p", LIGAMENT_CASES, ids=lambda v: getattr(v, "name", v))
def test_every_ligament_parameter_round_trips_and_is_checked(law, p):
    """Through the element's row, its record (to_dict / from_dict), the model file, the sweep
    paths; a value outside the bounds is refused with a sentence naming the field."""
    v = inside(p)
    lig = _lig(law, **{p.name: v})
    if p.slot is not None:
        assert lig.law_parameters()[p.slot] == v
    paper = kneedyn.load_preset("moeinzadeh1983")
    model = _with_ac(paper, lig)
    rec = json.loads(json.dumps(model.to_dict()))
    assert rec["ligaments"]["AC"][p.record_key] == v
    assert kneedyn.KneeModel.from_dict(rec) == model
    d = paper_dict()
    ac = d["ligaments"]["AC"]
    ac.pop("prestrain")
    ac.update({"law": law.key, "stiffness": lig.stiffness, p.file_key: v})
    assert getattr(model_from_dict(d).ligament("AC"), p.name) == v
    d["ligaments"]["AC"][p.file_key] = {"value": v, "unit": "furlong"}
    with pytest.raises(InputError, match=rf"ligaments\.AC\.{p.file_key}: unit 'furlong' is not accepted; give the value in"):
        model_from_dict(d)
    d["ligaments"]["AC"][p.file_key] = outside(p)
    with pytest.raises(InputError, match=rf"ligaments\.AC\.{p.name}: a {law.key} ligament needs"):
        model_from_dict(d)
    assert base_value(model, {}, f"ligaments.AC.{p.name}") == v
    assert parameter_unit(f"ligaments.AC.{p.name}", model) == p.unit
    changed, _ = with_values(model, {}, (f"ligaments.AC.{p.name}",), (inside(p) * 1.1 if p.upper is None else v,))
    assert getattr(changed.ligament("AC"), p.name) == (inside(p) * 1.1 if p.upper is None else v)


@pytest.mark.parametrize("law,p", [c for c in LIGAMENT_CASES if c[1] in c[0].parameters], ids=lambda v: getattr(v, "name", v))
def test_every_tendon_parameter_round_trips(law, p):
    knee = kneedyn.load_preset("knee-with-patella")
    t = knee.patella.tendon
    stiffness = 30e6 if law == LigamentLaw.QUADRATIC else t.stiffness
    kw = {"stiffness": stiffness, "transition_strain": Ligament.transition_strain, "damping": Ligament.damping,
          p.name: inside(p)}
    tendon = dataclasses.replace(t, law=law, **kw)
    model = knee.replace(patella=dataclasses.replace(knee.patella, tendon=tendon))
    described = model.patella.tendon.describe()
    assert described[p.record_key] == inside(p)
    assert kneedyn.KneeModel.from_dict(json.loads(json.dumps(model.to_dict()))) == model
    assert f"patella.tendon.{p.name}" in parameter_paths(model)


@pytest.mark.parametrize("law,p", CONTACT_CASES, ids=lambda v: getattr(v, "name", v))
def test_every_contact_parameter_round_trips_and_is_checked(law, p):
    v = inside(p)
    c = _valid_contact(law, **{p.name: v})
    assert c.describe()[p.record_key] == v
    assert TibiofemoralContact.from_record(json.loads(json.dumps(c.describe()))) == c
    if p.slot is not None:
        radius = 0.05 if c.foundation else None
        assert c.params(radius)[p.slot] == v
    with pytest.raises(InputError, match=rf"contact\.{p.name}: a {law.key} contact needs"):
        _valid_contact(law, **{p.name: outside(p)})
    d = paper_dict()
    d["contact"] = {"law": law.key, **{q.file_key: getattr(c, q.name) for q in law.parameters
                                       if getattr(c, q.name) is not None and not (q.name == "dissipation" and c.restitution)}}
    model = model_from_dict(d)
    assert model.contact == c
    assert base_value(model, {}, f"contact.{p.name}") == v
    assert parameter_unit(f"contact.{p.name}", model) == p.unit


@pytest.mark.parametrize("law", list(ContactLaw))
def test_a_contact_takes_no_parameter_its_declaration_does_not_name(law):
    own = {p.name for p in law.parameters}
    for name, p in contact_mod.every_parameter().items():
        if name in own:
            continue
        with pytest.raises(InputError, match=rf"contact\.{name}: a {law.key} contact has no {name}"):
            _valid_contact(law, **{name: inside(p) if p.default != inside(p) else inside(p) + 1.0})


def test_a_parameter_added_to_a_declaration_appears_in_the_row_the_record_and_the_sweep_paths(monkeypatch):
    """Give the paper's law Blankevoort's transition strain (slot 1): the ligament's row, its
    record, its checks and the sweep paths follow, with no other change."""
    extra = lig_mod.LAW_PARAMETERS[LigamentLaw.BLANKEVOORT1991][1]
    monkeypatch.setitem(lig_mod.LAW_PARAMETERS, LigamentLaw.QUADRATIC,
                        lig_mod.LAW_PARAMETERS[LigamentLaw.QUADRATIC] + (extra,))
    lig = _lig(LigamentLaw.QUADRATIC, transition_strain=0.08)
    assert lig.law_parameters()[extra.slot] == 0.08
    assert lig.record()["transition_strain"] == 0.08
    with pytest.raises(InputError, match=r"ligaments\.AC\.transition_strain: a quadratic ligament needs"):
        _lig(LigamentLaw.QUADRATIC, transition_strain=-1.0)
    paper = kneedyn.load_preset("moeinzadeh1983")
    assert "ligaments.AC.transition_strain" in parameter_paths(paper)
    assert parameter_unit("ligaments.AC.transition_strain", paper) == "1"


def test_a_path_the_declaration_does_not_know_is_refused_with_a_sentence():
    paper = kneedyn.load_preset("moeinzadeh1983")
    with pytest.raises(InputError, match=r"ligaments\.AC\.damping: ligament AC \(quadratic law\) has no parameter 'damping'"):
        base_value(paper, {}, "ligaments.AC.damping")
    with pytest.raises(InputError, match=r"contact\.modulus: the model's contact is rigid: give it \[contact\] law = "
                                         r"'elastic-foundation' or 'elastic-foundation-log'"):
        with_values(paper, {}, ("contact.modulus",), (1e6,))
    with pytest.raises(InputError, match=r"contact\.friction: no contact law has a parameter 'friction'"):
        base_value(paper, {}, "contact.friction")
    with pytest.raises(InputError, match="not a parameter path"):
        base_value(paper, {}, "tibia.colour")


def test_every_presets_record_round_trips_and_every_path_has_a_value():
    for name in available_presets():
        model = kneedyn.load_preset(name)
        assert kneedyn.KneeModel.from_dict(json.loads(json.dumps(model.to_dict()))) == model, name
        for path in parameter_paths(model):
            assert np.isfinite(base_value(model, {}, path)), path


def test_a_model_file_unchanged_by_the_declaration_loads_as_before():
    """The keys of a shipped ligament table and the tendon's reference_strain, whatever its law."""
    d = read_toml(preset_path("knee-with-patella"), "model")
    knee = model_from_dict(copy.deepcopy(d))
    t = d["patella"]["tendon"]
    t.update(law="quadratic", stiffness=30e6)
    for k in ("transition_strain", "damping"):
        t.pop(k, None)
    assert model_from_dict(d).patella.tendon.law == LigamentLaw.QUADRATIC
    t["damping"] = 1.0
    with pytest.raises(InputError, match=r"patella\.tendon\.damping: the quadratic law has no damping"):
        model_from_dict(d)
    assert knee.patella.tendon.law == LigamentLaw.BLANKEVOORT1991


def test_a_parameter_added_to_a_contact_declaration_appears_in_the_record_and_the_sweep_paths(monkeypatch):
    """Give Hertz's law a dissipation (Hunt-Crossley's, slot PAR_DISSIPATION): the checks, the
    row, the record and the sweep paths follow from the declaration alone."""
    extra = contact_mod.LAW_PARAMETERS[ContactLaw.HUNT_CROSSLEY][2]
    monkeypatch.setitem(contact_mod.LAW_PARAMETERS, ContactLaw.HERTZ, contact_mod.LAW_PARAMETERS[ContactLaw.HERTZ] + (extra,))
    c = TibiofemoralContact(ContactLaw.HERTZ, 1e10, dissipation=0.5)
    assert c.params()[extra.slot] == 0.5 and c.describe()[extra.record_key] == 0.5
    with pytest.raises(InputError, match=r"contact\.dissipation: a hertz contact needs a dissipation c >= 0 s/m"):
        TibiofemoralContact(ContactLaw.HERTZ, 1e10, dissipation=-1.0)
    model = kneedyn.load_preset("moeinzadeh1983").replace(contact=c)
    assert parameter_paths(model)["contact.dissipation"] == "s/m" and base_value(model, {}, "contact.dissipation") == 0.5


def test_the_ligament_kernel_reads_the_declared_slots():
    """``law_force`` and ``law_energy`` read ``par[m, k]`` at literal slots (compiled code, left as
    it is): each one a slot the declaration gives, and each declared slot read."""
    import inspect
    import re

    read = set()
    for f in (lig_mod.law_force, lig_mod.law_energy):
        read.update(int(k) for k in re.findall(r"par\[m, (\d+)\]", inspect.getsource(f.py_func)))
    declared = {p.slot for law in LigamentLaw for p in law.parameters if p.slot is not None}
    assert read == declared
