"""kneedyn.mesh: STL reading (binary, ASCII) and plane sections against shapes with known sections."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from kneedyn.errors import InputError
from kneedyn.mesh import Plane, articular_edge, read_stl, section_mesh, section_segments


def uv_sphere(radius: float, n_lat: int = 90, n_lon: int = 180, centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A closed triangulated sphere (its vertices on the sphere), (n, 3, 3) float32-exact values."""
    th = np.linspace(0.0, math.pi, n_lat + 1)
    ph = np.linspace(0.0, 2.0 * math.pi, n_lon + 1)
    v = np.stack([np.outer(np.sin(th), np.cos(ph)), np.outer(np.sin(th), np.sin(ph)),
                  np.outer(np.cos(th), np.ones_like(ph))], axis=-1) * radius + np.asarray(centre)
    tris = []
    for i in range(n_lat):
        for j in range(n_lon):
            a, b, c, d = v[i, j], v[i + 1, j], v[i + 1, j + 1], v[i, j + 1]
            if i > 0:
                tris.append((a, b, d))
            if i < n_lat - 1:
                tris.append((b, c, d))
    return np.asarray(tris).astype(np.float32).astype(np.float64)


def write_binary(path, tri):
    rec = np.zeros(tri.shape[0], dtype=[("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["v"] = tri
    with open(path, "wb") as fh:
        fh.write(b"test mesh".ljust(80, b" "))
        fh.write(np.uint32(tri.shape[0]).tobytes())
        fh.write(rec.tobytes())


def write_ascii(path, tri):
    lines = ["solid test"]
    for t in tri:
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}" for p in t]
        lines += ["    endloop", "  endfacet"]
    lines.append("endsolid test")
    path.write_text("\n".join(lines) + "\n")


R = 0.02


@pytest.fixture(scope="module")
def sphere():
    return uv_sphere(R)


@pytest.mark.parametrize("z", [0.0, 0.007, -0.012])
@pytest.mark.parametrize("side", ["superior", "inferior", "anterior", "posterior"])
def test_the_section_of_a_sphere_is_its_circle(sphere, z, side):
    r = math.sqrt(R * R - z * z)
    sec = articular_edge(sphere, Plane(2, z), side, points=50)
    assert sec.u.size == 50
    # the facets' chords lie inside the sphere by at most R (1 - cos(dphi / 2)) (+ the latitude's)
    chord = R * (1.0 - math.cos(math.pi / 90.0)) * 2.0
    expect = np.sqrt(np.maximum(r * r - sec.u ** 2, 0.0))
    sign = 1.0 if side in ("superior", "anterior") else -1.0
    err = np.abs(sec.v - sign * expect)
    core = np.abs(sec.u) < 0.9 * r  # near the ends the edge is steep: compare the middle
    assert err[core].max() < 2.0 * chord
    assert sec.u.min() > -r - 1e-9 and sec.u.max() < r + 1e-9
    assert sec.u.max() - sec.u.min() > 1.9 * r * 0.99


def test_every_cut_is_one_segment_per_crossed_facet_and_the_segments_lie_on_the_plane_circle(sphere):
    segs = section_segments(sphere, Plane(2, 0.005))
    r = math.sqrt(R * R - 0.005 ** 2)
    radii = np.hypot(segs[..., 0], segs[..., 1])
    assert radii.max() <= r + 1e-7 and radii.min() > r * 0.999  # ends on the facets' edges, inside the sphere
    assert segs.shape[0] >= 180  # every facet of the latitude band it crosses


def test_binary_and_ascii_stl_give_the_same_section(tmp_path, sphere):
    b, a = tmp_path / "s-bin.stl", tmp_path / "s-ascii.stl"
    write_binary(b, sphere)
    write_ascii(a, sphere)
    tb, ta = read_stl(b), read_stl(a)
    assert tb.shape == ta.shape == sphere.shape
    np.testing.assert_allclose(ta, tb, rtol=0, atol=1e-12)
    sb = section_mesh(b, "z=0.004", "superior", points=40)
    sa = section_mesh(a, "z=0.004", "superior", points=40)
    np.testing.assert_allclose(sa.u, sb.u, atol=1e-12)
    np.testing.assert_allclose(sa.v, sb.v, atol=1e-12)


def test_units_and_other_axis_planes(tmp_path, sphere):
    p = tmp_path / "mm.stl"
    write_binary(p, sphere * 1e3)  # the same sphere in millimetres
    sec = section_mesh(p, "x=0.0", "superior", points=30, unit="mm")
    assert sec.columns == ("z", "y")  # a plane x = c: the edge along y against z
    assert abs(sec.v.max() - R) < 1e-4


def test_max_slope_keeps_the_cap_of_the_circle(sphere):
    sec = articular_edge(sphere, Plane(2, 0.0), "superior", points=200, max_slope_deg=45.0)
    half = R * math.sin(math.radians(45.0))  # the circle's slope reaches 45 deg at |x| = R sin 45
    assert abs(sec.u.max() - half) < 0.01 * R and abs(sec.u.min() + half) < 0.01 * R
    with pytest.raises(InputError, match="max_slope"):
        articular_edge(sphere, Plane(2, 0.0), "superior", max_slope_deg=95.0)


def test_the_csv_reads_back_for_fit_profile(tmp_path, sphere):
    from kneedyn.fit import fit_profile, fit_profile_csv

    sec = articular_edge(sphere, Plane(2, 0.0), "superior", points=40, trim=0.006)
    path = sec.write_csv(tmp_path / "pts.csv")
    fit = fit_profile_csv(path)
    direct = fit_profile(sec.u, sec.v)
    assert fit.n_points == 40
    assert fit.degree == direct.degree >= 2
    np.testing.assert_allclose(fit.coefficients, direct.coefficients, rtol=1e-6, atol=1e-9)
    assert fit.residual_sd[fit.degree] < 2e-4  # a circle's cap to 45 deg, within 0.2 mm


@pytest.mark.parametrize("case, field", [
    ("missing", "missing.stl"), ("text", "hello.stl"), ("misses", "plane"), ("badplane", "plane"), ("side", "side"),
    ("truncated", "short.stl")])
def test_bad_input_names_the_field(tmp_path, sphere, case, field):
    good = tmp_path / "good.stl"
    write_binary(good, sphere)
    with pytest.raises(InputError) as exc:
        if case == "missing":
            section_mesh(tmp_path / "missing.stl", "z=0")
        elif case == "text":
            (tmp_path / "hello.stl").write_text("hello, not a mesh\n")
            section_mesh(tmp_path / "hello.stl", "z=0")
        elif case == "misses":
            section_mesh(good, "z=0.5")
        elif case == "badplane":
            section_mesh(good, "q=1")
        elif case == "side":
            section_mesh(good, "y=0", side="superior")  # a y plane holds no superior edge
        else:
            (tmp_path / "short.stl").write_bytes(good.read_bytes()[:200])
            section_mesh(tmp_path / "short.stl", "z=0")
    assert field in exc.value.field
    assert str(exc.value).count(". ") == 0 or str(exc.value).endswith(".")


def test_the_cli_writes_points_and_refuses_bad_input_with_exit_2(tmp_path, sphere):
    good = tmp_path / "good.stl"
    write_binary(good, sphere)
    out = tmp_path / "pts.csv"
    cmd = [sys.executable, "-m", "kneedyn.cli"]
    ok = subprocess.run(cmd + ["section-mesh", str(good), "--plane", "z=0.01", "--side", "inferior", "--out", str(out)],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    rows = out.read_text().splitlines()
    assert rows[1] == "x_m,y_m" and len(rows) == 62
    bad = subprocess.run(cmd + ["section-mesh", str(good), "--plane", "z=0.5", "--out", str(out)], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2
    assert "plane" in bad.stderr and "misses" in bad.stderr


def test_the_import_commands_keep_kneedyn_help_light():
    code = "import sys, kneedyn.cli; bad = [m for m in ('numpy', 'scipy', 'trimesh') if m in sys.modules]; print(bad)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
