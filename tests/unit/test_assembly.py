"""The planar multibody assembly: invariants over every registered element kind.

The cases below cover each registry (ligament laws, contact laws, body-load kinds, gravity, a
second moving body); :func:`test_every_registered_kind_has_a_case` fails when a new law or kind
is registered without one, so a new element is tested by the tangent, consistency and (in
``tests/integration/test_invariants.py``) energy and order tests the day it is added.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import kneedyn
from kneedyn.model.assembly import ContactLaw, Elements, Unknown, assemble, build_system, run_state
from kneedyn.model.ligaments import LigamentLaw
from kneedyn.model.loads import BodyLoadKind
from kneedyn.solve.newmark import initial_state, newmark_system


from tests.element_cases import CASES, paper_elements, with_loads


def test_every_registered_kind_has_a_case(paper_model):
    laws, contacts, loads, gravity, bodies = set(), set(), set(), False, 1
    for make in CASES.values():
        el = make(paper_model)
        laws |= {f.law for f in el.forces}
        contacts |= {c.law for c in el.contacts}
        loads |= {ld.kind for ld in el.loads}
        gravity |= any(g != 0.0 for g in el.gravity)
        bodies = max(bodies, len(el.bodies))
    assert laws == set(LigamentLaw)
    assert contacts == set(ContactLaw)
    assert loads == set(BodyLoadKind)
    assert gravity and bodies >= 2


def _state(el, rng, dalpha):
    """A perturbed state with some ligaments taut and a non-zero contact force."""
    S = build_system(el)
    z = el.start_vector()
    z[2] += dalpha
    z[S.kind == Unknown.FORCE] = 150.0
    scale = np.where(S.kind == Unknown.ANGLE, 1e-2, np.where(S.kind == Unknown.FORCE, 10.0, 2e-3))
    z = z + rng.normal(size=z.size) * scale
    v = rng.normal(size=S.nq) * 0.2
    acc = rng.normal(size=S.nq) * 5.0
    mags = np.array([60.0 * (k + 1) / len(el.loads) for k in range(len(el.loads))])
    return S, z, v, acc, mags


def _residual(S, z, v, acc, mags, el):
    n, nq, nf = z.size, S.nq, len(el.forces)
    R, K, C = np.zeros(n), np.zeros((n, n)), np.zeros((n, nq))
    f, L, Ld = np.zeros(nf), np.zeros(nf), np.zeros(nf)
    assemble(S, run_state(S), z, v, acc, mags, R, K, C, np.zeros(nq), np.zeros((nq // 3, 2)), f, L, Ld)
    return R, K, C, f


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("dalpha", [-0.3, -0.6])
def test_tangent_matches_central_differences(paper_model, rng, case, dalpha):
    """dR/dz and dR/dq' of the assembly against central differences (h = 1e-6 of each scale)."""
    el = CASES[case](paper_model)
    S, z, v, acc, mags = _state(el, rng, dalpha)
    R, K, C, force = _residual(S, z, v, acc, mags, el)
    assert (force > 0).sum() >= 2, "the perturbed state must exercise taut elements"
    fd, fdv = _central_differences(S, z, v, acc, mags, el)
    row = np.abs(fd).max(axis=1, keepdims=True)  # rows mix N and m units
    np.testing.assert_allclose(K / row, fd / row, atol=1e-7)
    Cm = C if S.has_rate else np.zeros_like(C)
    np.testing.assert_allclose(Cm, fdv, atol=1e-6 * max(1.0, np.abs(fdv).max()))


def _central_differences(S, z, v, acc, mags, el):
    """dR/dz (h = 1e-6 of each unknown's scale) and dR/dq' (every row: a compliant contact's
    force row depends on q' too) of the assembly's residual, by central differences."""
    scale = np.where(S.kind == Unknown.FORCE, 10.0, 1e-3)
    fd = np.zeros((z.size, z.size))
    for j in range(z.size):
        h = 1e-6 * scale[j]
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        fd[:, j] = (_residual(S, zp, v, acc, mags, el)[0] - _residual(S, zm, v, acc, mags, el)[0]) / (2 * h)
    fdv = np.zeros((z.size, S.nq))
    for j in range(S.nq):
        vp, vm = v.copy(), v.copy()
        vp[j] += 1e-6
        vm[j] -= 1e-6
        fdv[:, j] = (_residual(S, z, vp, acc, mags, el)[0] - _residual(S, z, vm, acc, mags, el)[0]) / 2e-6
    return fd, fdv


#: the compliant laws' cases. These tests found the damped laws' -dF/d rate * d rate/dz entering K
#: with the wrong sign (d rate/dx0 = w ny, d rate/dy0 = -w nx, d rate/dx_c = -(n' . v0 + w d(a x n)/dx_c));
#: fixed with a new compliant adaptive fixture (its Newton iterations 1939 -> 1647)
COMPLIANT = [c for c in sorted(CASES) if c.startswith("contact-") and c != "contact-rigid-unilateral"]


def _pressing(model, case):
    """The state of the row of ``case``'s own run where its pair presses hardest (a penetration,
    N > 0), its residual's K and C and their central differences."""
    from kneedyn.simulate import SolverSettings, integrate_elements

    el = CASES[case](model)
    raw = integrate_elements(el, settings=SolverSettings(t_end=0.035, dt=1e-4, stop_flexion_deg=None))
    S = raw.system
    iz = S.ct_z[0]
    k = int(np.argmax(raw.Z[:, iz]))
    z, v, mags = raw.Z[k].copy(), raw.V[k].copy(), raw.LD[k].copy()
    acc = np.zeros(S.nq)
    _, K, C, _ = _residual(S, z, v, acc, mags, el)
    assert z[iz] > 10.0  # it presses
    return el, S, iz, K, C, *_central_differences(S, z, v, acc, mags, el)


@pytest.mark.parametrize("case", COMPLIANT)
def test_a_pressing_compliant_contact_has_the_tangent_of_its_law(paper_model, case):
    """The perturbed states above part a compliant pair's profiles (its force row is N - 0 there,
    and its law's dN/d delta and dN/d delta' go untested): here dR/dz at the row of the case's own
    run where the pair presses hardest, against central differences."""
    _, S, iz, K, _, fd, _ = _pressing(paper_model, case)
    row = np.abs(fd).max(axis=1, keepdims=True)
    np.testing.assert_allclose(K / row, fd / row, atol=1e-6)
    assert np.abs(fd[iz + 1, :S.nq]).max() > 1e3  # the force row depends on the penetration


@pytest.mark.parametrize("case", [c if isinstance(c, str) else c.values[0] for c in COMPLIANT])
def test_a_pressing_compliant_contact_has_the_rate_tangent_of_its_law(paper_model, case):
    """dR/dq' there: a law with a rate term (and no restitution memory, which a fresh run state
    lacks) must show it in C."""
    el, S, iz, _, C, _, fdv = _pressing(paper_model, case)
    Cm = C if S.has_rate else np.zeros_like(C)
    np.testing.assert_allclose(Cm, fdv, atol=1e-6 * max(1.0, np.abs(fdv).max()))
    if el.contacts[0].law.rate_dependent and S.ct_par[0, 3] == 0.0:  # PAR_CHI: no restitution memory needed
        assert np.abs(fdv[iz + 1]).max() > 1.0


@pytest.mark.parametrize("case", sorted(CASES))
def test_newton_matrix_is_the_derivative_of_the_newmark_residual(paper_model, rng, case):
    """The stepper's J = K + 2/h C + 4/h^2 M against central differences of its residual."""
    el = CASES[case](paper_model)
    S, z, v, acc, mags = _state(el, rng, -0.3)
    n, nq, nf = z.size, S.nq, len(el.forces)
    xn = z[:nq] - 1e-4
    vn, an = v, acc
    h = 1e-4

    def system(zz):
        res, jac = np.zeros(n), np.zeros((n, n))
        newmark_system(S, run_state(S), zz, xn, vn, an, 4 / h**2, 4 / h, h, mags, res, jac, np.zeros(nq), np.zeros(nq),
                            np.zeros(nq), np.zeros((z.size, nq)), np.zeros((nq // 3, 2)), np.zeros(nf), np.zeros(nf),
                            np.zeros(nf))
        return res, jac

    _, jac = system(z)
    scale = np.where(S.kind == Unknown.FORCE, 10.0, 1e-3)
    fd = np.zeros_like(jac)
    for j in range(n):
        d = 1e-6 * scale[j]
        zp, zm = z.copy(), z.copy()
        zp[j] += d
        zm[j] -= d
        fd[:, j] = (system(zp)[0] - system(zm)[0]) / (2 * d)
    row = np.abs(fd).max(axis=1, keepdims=True)
    np.testing.assert_allclose(jac / row, fd / row, atol=1e-7)


@pytest.mark.parametrize("case", sorted(CASES))
def test_initial_state_satisfies_motion_and_constraint_acceleration(paper_model, case):
    """At rest: M q'' = Q(q, N) and the constraints' acceleration vanishes along the computed
    z'' (a central difference of the constraint residuals, independent of the solve)."""
    el = CASES[case](paper_model)
    S = build_system(el)
    z = el.start_vector()
    n, nq, nf = z.size, S.nq, len(el.forces)
    mags = np.array([60.0, 0.0] + [20.0] * (len(el.loads) - 2))
    acc, zdd = np.zeros(nq), np.zeros(n)
    assert initial_state(S, run_state(S), z, mags, acc, zdd, np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros((z.size, nq)),
                         np.zeros((nq // 3, 2)), np.zeros(nf), np.zeros(nf), np.zeros(nf))
    R, K, _, _ = _residual(S, z, np.zeros(nq), acc, mags, el)
    Q = S.mass * acc - R[:nq]
    np.testing.assert_allclose(R[:nq], 0.0, atol=1e-9 * np.abs(Q).max())  # equations of motion
    np.testing.assert_allclose(R[nq:], 0.0, atol=1e-14)  # the start is on the constraint
    direction = zdd.copy()
    direction[S.kind == Unknown.FORCE] = 0.0  # multipliers do not enter the constraints
    h = 1e-6 / np.abs(direction).max()
    rp = _residual(S, z + h * direction, np.zeros(nq), acc, mags, el)[0][nq:]
    rm = _residual(S, z - h * direction, np.zeros(nq), acc, mags, el)[0][nq:]
    dphi = (rp - rm) / (2 * h)
    scale = np.abs(K[nq:, :] * direction).max(axis=1)
    # a compliant law's force row N - F(delta) is no constraint (F is not twice differentiable
    # at the untouched start, delta = 0): the start gives N = F(0) = 0 there, checked above
    rows = np.ones(n - nq, dtype=bool)
    for law, iz in zip(S.ct_law, S.ct_z):
        if ContactLaw(law).compliant:
            rows[iz + 1 - nq] = False
    np.testing.assert_allclose(dphi[rows] / scale[rows], 0.0, atol=1e-6)  # round-off of the difference; a wrong z'' gives O(1)
    assert np.abs(acc).max() > 0.0


def test_starting_configuration_reproduces_the_paper(paper_model):
    x0, y0, alpha = paper_model.start_pose()
    # p. 258: x0 = -20.16 cm, y0 = 17.49 cm, alpha = 234.79 deg (to the printed digits)
    assert round(x0 * 100, 2) == -20.16
    assert round(y0 * 100, 2) == 17.49
    assert round(math.degrees(alpha), 2) == 234.79


def test_ligaments_are_slack_at_the_start(paper_model):
    el = paper_elements(paper_model)
    np.testing.assert_allclose(paper_model.ligament_lengths(*paper_model.start_pose()), [f.slack_length for f in el.forces],
                               rtol=1e-15)


def test_unknown_layout_of_the_paper_knee(paper_model):
    """z = (x0, y0, alpha, N, x_c, x'_c), as the paper's Newton-Raphson iterates."""
    S = build_system(paper_elements(paper_model))
    assert list(S.kind) == [Unknown.LENGTH, Unknown.LENGTH, Unknown.ANGLE, Unknown.FORCE, Unknown.ABSCISSA, Unknown.ABSCISSA]
    assert S.nq == 3 and list(S.ct_z) == [3]


def test_contact_pair_must_start_on_the_femur(paper_model):
    el = paper_elements(paper_model)
    swapped = dataclasses.replace(el, contacts=(dataclasses.replace(el.contacts[0], profiles=(1, 0)),))
    with pytest.raises(kneedyn.InputError, match="first profile of a contact pair"):
        build_system(swapped)


def test_elements_are_plain_data(paper_model):
    """The element tables describe themselves (what result files record)."""
    d = with_loads(paper_model).describe()
    assert d["bodies"] == ["tibia"] and d["contacts"] == {"tibiofemoral": "rigid"}
    assert set(d["force_elements"]) == {"MC", "LC", "AC", "PC"}
    assert d["loads"] == {"F_ext": "force", "M_ext": "moment", "F_tt": "force", "M_x": "moment", "F_line": "line"}
    assert isinstance(paper_elements(paper_model), Elements)
