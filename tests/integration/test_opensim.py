"""OpenSim as an independent check of the ligament geometry and of the blankevoort1991 law.

OpenSim 4.6's ``Blankevoort1991Ligament`` is a separate, widely used implementation of the same
law. Each kneedyn ligament becomes one on a two-point path between the tibia (a body on a
``PlanarJoint`` whose coordinates rz, tx, ty are kneedyn's alpha, x0, y0: the tibial centre of
mass in the femur frame) and the ground (the femur). At 50 states (poses around the paper's
start, random velocities) lengths, lengthening speeds and tensions are compared with
kneedyn's element outputs. Conventions: OpenSim's ``damping_coefficient`` is kneedyn's c [N s
per unit strain]; both phase the damping in with the same quintic step over 0 < strain < 0.01.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import kneedyn
from kneedyn.model.assembly import build_system, element_state
from kneedyn.model.ligaments import LigamentLaw

osim = pytest.importorskip("opensim")


def _opensim_knee(model: kneedyn.KneeModel, l0: np.ndarray):
    m = osim.Model()
    m.setGravity(osim.Vec3(0, 0, 0))
    tib = osim.Body("tibia", model.tibia.mass, osim.Vec3(0), osim.Inertia(1.0, 1.0, model.tibia.inertia))
    m.addBody(tib)
    joint = osim.PlanarJoint("knee", m.getGround(), osim.Vec3(0), osim.Vec3(0), tib, osim.Vec3(0), osim.Vec3(0))
    m.addJoint(joint)
    ligs = []
    for k, lig in enumerate(model.ligaments):
        o = osim.Blankevoort1991Ligament()
        o.setName(lig.name)
        path = o.updGeometryPath()
        path.appendNewPathPoint(f"{lig.name}_tibia", tib, osim.Vec3(*lig.tibia, 0.0))
        path.appendNewPathPoint(f"{lig.name}_femur", m.getGround(), osim.Vec3(*lig.femur, 0.0))
        o.set_linear_stiffness(lig.stiffness)
        o.set_transition_strain(lig.transition_strain)
        o.set_damping_coefficient(lig.damping)
        o.set_slack_length(float(l0[k]))
        m.addForce(o)
        ligs.append(o)
    state = m.initSystem()
    return m, state, [joint.get_coordinates(i) for i in range(3)], ligs


@pytest.mark.parametrize("preset", ["moeinzadeh1983-blankevoort", "moeinzadeh1983"])
def test_ligament_lengths_speeds_and_forces_match_opensim(preset, rng):
    model = kneedyn.load_preset(preset)
    el = model.elements()
    S = build_system(el)
    l0 = np.array([f.slack_length for f in el.forces])
    m, state, coords, ligs = _opensim_knee(model, l0 * 0.97)  # taut: 3 % shorter slack lengths
    if preset == "moeinzadeh1983":  # the quadratic law: compare the path geometry only
        check_force = False
    else:
        check_force = True
        S = S._replace(fe_l0=l0 * 0.97)
    x0, y0, a0 = el.bodies[0].pose
    n = len(ligs)
    worst = {"L": 0.0, "Ld": 0.0, "F": 0.0}
    damped = 0
    for _ in range(50):
        q = np.array([x0, y0, a0]) + rng.normal(size=3) * np.array([3e-3, 3e-3, 0.15])
        v = rng.normal(size=3) * np.array([0.3, 0.3, 3.0])
        for c, val in zip(coords, (q[2], q[0], q[1])):
            c.setValue(state, float(val))
        for c, val in zip(coords, (v[2], v[0], v[1])):
            c.setSpeedValue(state, float(val))
        m.realizeDynamics(state)
        F, L, Ld = np.zeros(n), np.zeros(n), np.zeros(n)
        element_state(S, q, v, np.zeros((1, 2)), F, L, Ld)
        for k, o in enumerate(ligs):
            worst["L"] = max(worst["L"], abs(L[k] - o.getLength(state)) / o.getLength(state))
            worst["Ld"] = max(worst["Ld"], abs(Ld[k] - o.getLengtheningSpeed(state)) / max(abs(o.getLengtheningSpeed(state)), 1e-3))
            if check_force:
                ref = o.getTotalForce(state)
                worst["F"] = max(worst["F"], abs(F[k] - ref) / max(abs(ref), 1e-6))
                damped += o.getDampingForce(state) > 0.0
    assert worst["L"] <= 1e-9 and worst["Ld"] <= 1e-9, worst
    if check_force:
        assert worst["F"] <= 1e-6, worst
        assert damped >= 10  # the states exercise the damping, not only the spring
    print(f"{preset}: worst relative differences {worst}, damped states {damped}")
    assert model.ligaments[0].law == (LigamentLaw.BLANKEVOORT1991 if check_force else LigamentLaw.QUADRATIC)


def test_opensim_mass_properties_of_the_tibia():
    model = kneedyn.load_preset("moeinzadeh1983")
    m, state, _, _ = _opensim_knee(model, np.ones(4))
    body = m.getBodySet().get("tibia")
    assert body.getMass() == pytest.approx(model.tibia.mass, rel=1e-15)
    assert body.getInertia().getMoments().get(2) == pytest.approx(model.tibia.inertia, rel=1e-15)
    assert math.isfinite(m.calcMassCenterPosition(state).get(0))
