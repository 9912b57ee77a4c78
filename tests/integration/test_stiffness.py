"""The stiffness check: the highest natural frequency of the linearized model, verified against
the minimal-coordinate reference at an equilibrium, and the warning it gives when omega dt is
too large for the documented accuracy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import root

import kneedyn
from kneedyn.model.loads import paper_force, paper_moment
from kneedyn.simulate import OMEGA_DT_LIMIT, highest_frequency
from kneedyn.solve.newmark import initial_state
from kneedyn.solve.reference import reference_rhs
from kneedyn.model.assembly import build_system, run_state

HOLD = 60.0  # N: a constant extending force, held by the taut ligaments at the equilibrium


def _reference_acc(S, y):
    nf = S.fe_law.shape[0]
    guess, out = np.zeros((1, 2)), np.zeros((1, 5))
    dy = reference_rhs(0.0, y, S, np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64), np.zeros(1, dtype=np.int64), guess, np.zeros(1),
                       np.array([HOLD, 0.0]), np.zeros(3), np.zeros((1, 2)), np.zeros(nf), np.zeros(nf), np.zeros(nf), out)
    return dy[2:4]


def test_frequencies_match_the_reference_at_an_equilibrium():
    """At rest under a held 60 N (the Blankevoort preset: its linear toe-free region keeps the
    root-finder well posed; damping does not enter at rest), both formulations' vibration frequencies agree.

    The reference's are the eigenvalues of -d q''/dq of its 2-DOF ODE in the contact
    coordinates (central differences, h = 1e-7 m); the assembly's come from its DAE tangent.
    Tolerance 1e-5 relative: the differences' truncation and round-off (h^2 f''' ~ 1e-10 and
    eps/h ~ 1e-9 of the scale) with a wide margin.
    """
    held = kneedyn.TabulatedLoad((0.0, 1.0), (HOLD, HOLD), outside="hold")
    el = kneedyn.load_preset("moeinzadeh1983-blankevoort").elements((paper_force(held), paper_moment(kneedyn.ZeroLoad())))
    S = build_system(el)
    z = el.start_vector()
    # a guess inside the swing of the run under this load (flexion about 30 deg)
    eq = root(lambda q: _reference_acc(S, np.array([q[0], q[1], 0.0, 0.0, 0.0])), [-0.034, 0.0258], tol=1e-13)
    assert eq.success
    xc, xpc = eq.x
    y = np.array([xc, xpc, 0.0, 0.0, 0.0])
    assert np.abs(_reference_acc(S, y)).max() < 1e-8
    h = 1e-7
    jac = np.zeros((2, 2))
    for j in range(2):
        e = np.zeros(5)
        e[j] = h
        jac[:, j] = (_reference_acc(S, y + e) - _reference_acc(S, y - e)) / (2 * h)
    w_ref = np.sqrt(np.abs(np.linalg.eigvals(-jac))).max()
    # the same pose in the assembly's unknowns, its contact force from the initial-state solve
    from kneedyn.model.contact import contact_pose

    c, pf, pt = S.prof_c, S.ct_prof[0, 0], S.ct_prof[0, 1]
    z[:3] = contact_pose(c, pf, S.prof_n[pf], pt, S.prof_n[pt], xc, xpc)
    z[4:6] = xc, xpc
    nq, nf = S.nq, len(el.forces)
    acc = np.zeros(nq)
    initial_state(S, run_state(S), z, np.array([HOLD, 0.0]), acc, np.zeros(z.size), np.zeros(nq), np.zeros(nq), np.zeros(nq),
                  np.zeros((z.size, nq)), np.zeros((1, 2)), np.zeros(nf), np.zeros(nf), np.zeros(nf))
    assert np.abs(acc).max() < 1e-6  # the equilibrium, seen by the assembly too
    w = highest_frequency(S, z, np.zeros(nq), np.array([HOLD, 0.0]))
    assert w > 10.0  # taut ligaments: a real vibration
    assert w == pytest.approx(w_ref, rel=1e-5)


def _stiff(model, factor):
    return model.replace(ligaments=tuple(dataclasses.replace(l, stiffness=l.stiffness * factor) if l.name == "AC" else l
                                         for l in model.ligaments))


def test_the_paper_case_is_well_resolved_and_a_stiff_ligament_warns(paper_model):
    ok = kneedyn.simulate(paper_model, kneedyn.RectangularPulse(60.0, 0.05), t_end=0.2)
    s = ok.metadata["stiffness"]
    assert 0 < s["omega_max_dt"] < OMEGA_DT_LIMIT / 2 and ok.metadata["warnings"] == []
    stiff = kneedyn.simulate(_stiff(paper_model, 3e5), kneedyn.RectangularPulse(60.0, 0.05), t_end=0.2)
    s = stiff.metadata["stiffness"]
    assert s["omega_max_dt"] > OMEGA_DT_LIMIT
    assert "reduce dt below" in stiff.metadata["warnings"][0]
    # the warning's advice works: at the dt it names the check passes
    dt = float(stiff.metadata["warnings"][0].rsplit("below ", 1)[1].split(" s")[0]) / 2
    dt = 0.2 / np.ceil(0.2 / dt)
    fine = kneedyn.simulate(_stiff(paper_model, 3e5), kneedyn.RectangularPulse(60.0, 0.05), t_end=0.2, dt=dt)
    assert fine.metadata["warnings"] == []


def test_the_cli_prints_the_warning(tmp_path, paper_model):
    from typer.testing import CliRunner

    from kneedyn.cli import app
    from kneedyn.presets import preset_path

    text = preset_path("moeinzadeh1983").read_text()
    f = tmp_path / "stiff.toml"
    f.write_text(text.replace("value = 30e6", "value = 9e12", 1))
    assert f.read_text() != text
    res = CliRunner().invoke(app, ["run", "--model", str(f), "--t-end", "0.1"])
    assert res.exit_code == 0, res.output
    assert "warning:" in res.output and "omega dt" in res.output


def test_each_row_is_checked_with_its_own_contact_mode():
    """A rigid-unilateral run that ends apart: the rows in contact are evaluated with the pair
    closed (its constraint in force), the rows apart with it open (issue 30)."""
    from kneedyn.simulate import SolverSettings, highest_frequency, integrate

    m = kneedyn.load_preset("moeinzadeh1983-unilateral")
    raw = integrate(m, kneedyn.RectangularPulse(180.0, 0.05), settings=SolverSettings(t_end=0.04))
    assert raw.contact_modes()[-1].tolist() == [1]  # apart at the end
    st = raw.stiffness_check()
    rows = {round(r["t_s"], 6): r for r in st["rows"]}
    assert rows[0.0]["open_pairs"] == 0 and any(r["open_pairs"] == 1 for r in st["rows"])
    k = int(np.argmax(raw.LF[:, 0]))
    closed = highest_frequency(raw.system, raw.Z[k], raw.V[k], raw.LD[k], run_state(raw.system, [0]))
    # the run's last mode, which the check used to apply to every row
    opened = highest_frequency(raw.system, raw.Z[k], raw.V[k], raw.LD[k], run_state(raw.system, [1]))
    assert rows[round(float(raw.time[k]), 6)]["omega_rad_s"] == closed
    assert abs(closed - opened) > 0.05 * closed  # measured 309.9 against 352.7 rad/s


@pytest.mark.parametrize("preset", ["moeinzadeh1983", "moeinzadeh1983-unilateral", "moeinzadeh1983-compliant",
                                    "moeinzadeh1983-blankevoort", "knee-with-patella", "lenhart2015-sagittal"])
def test_the_reduced_pencil_has_the_qz_algorithms_finite_eigenvalues(preset):
    """The stiffness check's eigenvalues (simulate.finite_eigenvalues: the pencil reduced to the
    coordinates the constraints leave free, solved by numpy) against SciPy's QZ algorithm on the
    whole bordered pencil, at every 25th row of a run of each preset (contact apart and closed in
    the unilateral one). The reduction is exact algebra, so they agree to round-off: each finite
    eigenvalue within 1e-7 of the largest (the QZ's own backward error is about eps times the
    pencil's norm, whose multiplier rows scale as the contact's stiffness)."""
    import scipy.linalg

    from kneedyn.simulate import SolverSettings, integrate, reduced_pencil, tangent

    raw = integrate(kneedyn.load_preset(preset), kneedyn.RectangularPulse(180.0, 0.05), settings=SolverSettings(t_end=0.1))
    S, nq = raw.system, raw.system.nq
    modes, mems = raw.contact_modes(), raw.contact_memories()
    B = np.zeros((S.kind.size, S.kind.size))
    B[np.arange(nq), np.arange(nq)] = S.mass[:nq]
    checked = set()
    for r in range(0, raw.rows, 25):
        K = tangent(S, raw.Z[r], raw.V[r], raw.LD[r], run_state(S, modes[r], mems[r]))
        reduced = reduced_pencil(K, S.mass[:nq])
        assert reduced is not None  # the structure's ranks are clear: no QZ fallback in any preset
        mine = np.linalg.eigvals(np.linalg.solve(reduced[1], reduced[0]))
        with np.errstate(all="ignore"):
            qz = scipy.linalg.eigvals(K, B)
        qz = qz[np.isfinite(qz)]
        assert mine.size == qz.size
        apart = np.abs(mine[:, None] - qz[None, :])  # each eigenvalue's distance to the other set's nearest
        assert max(apart.min(axis=0).max(), apart.min(axis=1).max()) <= 1e-7 * np.abs(qz).max()
        checked.add(int(modes[r].sum()))
    if preset.endswith("unilateral"):
        assert checked == {0, 1}  # rows in contact and apart


def test_the_stiffness_check_runs_without_scipy(monkeypatch, paper_model):
    """A run's stiffness check solves its eigenproblem with numpy alone: with SciPy's linear
    algebra made unimportable, the paper case's check gives the same omega_max (a warm ``kneedyn
    run`` spent about 0.13 s importing ``scipy.linalg`` for it)."""
    import sys

    from kneedyn.simulate import SolverSettings, integrate

    raw = integrate(paper_model, kneedyn.RectangularPulse(60.0, 0.05), settings=SolverSettings(t_end=0.2))
    expected = raw.stiffness_check()
    monkeypatch.setitem(sys.modules, "scipy.linalg", None)  # "import scipy.linalg" raises ImportError
    assert raw.stiffness_check() == expected
    assert expected["omega_max_rad_s"] > 0.0
