"""Kinematics and the analytic Jacobian of the Newmark system."""

import math

import numpy as np
import pytest

from kneedyn.model.knee import contact_constraints, tibia_loads
from kneedyn.solve.newmark import initial_state, newmark_system


def test_starting_configuration_reproduces_the_paper(paper_model):
    x0, y0, alpha = paper_model.start_pose()
    # p. 258: x0 = -20.16 cm, y0 = 17.49 cm, alpha = 234.79 deg (to the printed digits)
    assert round(x0 * 100, 2) == -20.16
    assert round(y0 * 100, 2) == 17.49
    assert round(math.degrees(alpha), 2) == 234.79


def test_start_pose_satisfies_the_contact_conditions(paper_model):
    arr = paper_model.arrays()
    x0, y0, a = paper_model.start_pose()
    r = np.zeros(3)
    j = np.zeros((3, 5))
    contact_constraints(arr.cf, arr.ct, x0, y0, a, paper_model.start.femur_x, paper_model.start.tibia_x, r, j)
    np.testing.assert_allclose(r, 0.0, atol=1e-15)


def test_ligaments_are_slack_at_the_start(paper_model):
    arr = paper_model.arrays()
    np.testing.assert_allclose(paper_model.ligament_lengths(*paper_model.start_pose()), arr.l0, rtol=1e-15)


def _packed(model):
    arr = model.arrays()
    return (arr.cf, arr.ct, arr.inertia, arr.law, arr.par, arr.tib, arr.fem, arr.l0)


def _system(m, z, xn, vn, an, dt, fe, me, nlig):
    res = np.zeros(6)
    jac = np.zeros((6, 6))
    newmark_system(m, z, xn, vn, an, 4 / dt**2, 4 / dt, fe, me, res, jac, np.zeros(3), np.zeros((3, 5)),
                   np.zeros(3), np.zeros((3, 5)), np.zeros(nlig), np.zeros(nlig))
    return res, jac


@pytest.mark.parametrize("dalpha", [0.0, -0.3, -0.6])
def test_analytic_jacobian_matches_central_differences(paper_model, rng, dalpha):
    """Every entry of the 6x6 Newton matrix against a central difference (h ~ 1e-6 of scale)."""
    m = _packed(paper_model)
    x0, y0, a = paper_model.start_pose()
    z = np.array([x0, y0, a + dalpha, 150.0, paper_model.start.femur_x, paper_model.start.tibia_x])
    z += rng.normal(size=6) * np.array([2e-3, 2e-3, 1e-2, 10.0, 2e-3, 2e-3])
    xn, vn, an = z[:3] - 1e-4, np.array([0.1, -0.2, -2.0]), np.array([3.0, 1.0, -40.0])
    dt = 1e-4
    _, jac = _system(m, z, xn, vn, an, dt, 60.0, 2.0, 4)
    scale = np.array([1e-3, 1e-3, 1e-3, 10.0, 1e-3, 1e-3])
    fd = np.zeros((6, 6))
    for j in range(6):
        h = 1e-6 * scale[j]
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        fd[:, j] = (_system(m, zp, xn, vn, an, dt, 60.0, 2.0, 4)[0] - _system(m, zm, xn, vn, an, dt, 60.0, 2.0, 4)[0]) / (2 * h)
    # entries are compared relative to the size of their row (rows mix N and m units)
    row = np.abs(fd).max(axis=1, keepdims=True)
    np.testing.assert_allclose(jac / row, fd / row, atol=1e-7)


def test_some_ligament_is_taut_in_the_jacobian_test(paper_model):
    """Guard: the Jacobian test above exercises the ligament terms, not only slack springs."""
    arr = paper_model.arrays()
    x0, y0, a = paper_model.start_pose()
    q, dq = np.zeros(3), np.zeros((3, 5))
    force, length = np.zeros(4), np.zeros(4)
    tibia_loads(arr.cf, arr.law, arr.par, arr.tib, arr.fem, arr.l0, x0, y0, a - 0.6, 0.0, -0.03, 0.0, 0.0, q, dq, force, length)
    assert (force > 0).sum() >= 2


def test_initial_state_is_consistent(paper_model):
    """At rest the accelerations satisfy the twice-differentiated contact conditions."""
    m = _packed(paper_model)
    arr = paper_model.arrays()
    x0, y0, a = paper_model.start_pose()
    z = np.array([x0, y0, a, 0.0, paper_model.start.femur_x, paper_model.start.tibia_x])
    acc = np.zeros(3)
    n0 = initial_state(m, z, 60.0, 0.0, acc, np.zeros(4), np.zeros(4))
    # Equations of motion with N0
    q, dq = np.zeros(3), np.zeros((3, 5))
    tibia_loads(arr.cf, arr.law, arr.par, arr.tib, arr.fem, arr.l0, x0, y0, a, n0, z[4], 60.0, 0.0, q, dq, np.zeros(4), np.zeros(4))
    np.testing.assert_allclose(arr.inertia * acc, q, rtol=1e-10, atol=1e-10)
    assert abs(acc[2]) > 0.0
