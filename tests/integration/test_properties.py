"""Invariants over randomly perturbed models and loads (Hypothesis, derandomized for CI)."""

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import kneedyn

BASE = kneedyn.load_preset("moeinzadeh1983")


@st.composite
def cases(draw):
    ligs = []
    for lig in BASE.ligaments:
        k = lig.stiffness * draw(st.floats(0.5, 2.0))
        dx = draw(st.floats(-0.004, 0.004))
        ligs.append(dataclasses.replace(lig, stiffness=k, tibia=(lig.tibia[0] + dx, lig.tibia[1])))
    mass = draw(st.floats(1.5, 4.0))
    model = BASE.replace(ligaments=tuple(ligs), tibia=kneedyn.Tibia(mass, 0.035 * mass / 2.2))
    cls = draw(st.sampled_from([kneedyn.RectangularPulse, kneedyn.ExpSinePulse]))
    load = cls(draw(st.floats(20.0, 180.0)), draw(st.floats(0.03, 0.15)))
    return model, load


@settings(max_examples=25, deadline=None, derandomize=True)
@given(cases())
def test_invariants_hold_for_perturbed_knees(case):
    model, load = case
    r = kneedyn.simulate(model, force=load, t_end=0.25, stop_at_turning_point=True, throw=False)
    t = r.table
    assert not r.status.is_error, r.message
    # tension-only ligaments, F = K dL^2 where stretched
    for lig in model.ligaments:
        F, dL = t[f"F_{lig.name}"].to_numpy(), t[f"dL_{lig.name}"].to_numpy()
        assert (F >= 0).all() and (F[dL <= 0] == 0).all()
    # the extension load extends the knee
    assert t["flexion"].min() < t["flexion"].iloc[0]
    # energy balance (frictionless contact does no work), as in the fixed-model test
    w = t["W_ext"].abs().max()
    assert np.abs(t["W_ext"] - t["KE"] - t["U_lig"]).max() <= 1e-4 * w
    # the contact points stay on their profiles' domains
    assert t["xc"].between(*model.femur_profile.domain).all()
    assert t["xpc"].between(*model.tibia_profile.domain).all()
