"""import-opensim on the shipped lenhart2015 knee (src/kneedyn/data/lenhart2015) and the preset it made."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from kneedyn.errors import InputError
from kneedyn.osim_import import import_opensim, read_osim, read_path_lengths
from kneedyn.presets import load_preset, preset_path

DATA = resources.files("kneedyn") / "data" / "lenhart2015"
OSIM = DATA / "lenhart2015.osim"
#: the command the shipped preset was written by (src/kneedyn/data/lenhart2015/NOTICE.md)
PRESET_ARGS = dict(tibiofemoral_contact="rigid", name="lenhart2015-sagittal",
                   path_lengths=read_path_lengths(DATA / "path-lengths.csv"))


@pytest.fixture(scope="module")
def imported():
    return import_opensim(OSIM, **PRESET_ARGS)


def test_the_files_and_their_licence_ship_with_the_package():
    for name in ("LICENSE", "NOTICE.md", "lenhart2015.osim", "Geometry/lenhart2015-R-tibia-cartilage.stl",
                 "Geometry/lenhart2015-R-patella-cartilage.stl", "Geometry/lenhart2015-R-femur-subchondral-bone.stl"):
        assert (DATA / name).is_file(), name
    assert "Apache License" in (DATA / "LICENSE").read_text()


def test_counts_read_from_the_osim(imported):
    r = imported.report
    assert r["n_bodies"] == 25
    assert r["n_bundles"] == 76
    assert r["n_tibiofemoral"] == 56 and r["n_patellar_tendon"] == 6
    assert sorted(r["dropped"]) == sorted([f"lPFL{k}" for k in range(1, 9)] + [f"mPFL{k}" for k in range(1, 7)])
    assert {g: d["n"] for g, d in r["groups"].items()} == {"MCL": 16, "ACL": 12, "PCL": 10, "LCL": 4, "PT": 6,
                                                            "other (not carried)": 14, "other": 14}
    assert r["n_muscles"] == 44
    assert set(r["quadriceps"]) == {"recfem_r", "vasint_r", "vaslat_r", "vasmed_r"}
    assert r["quadriceps_max_isometric_force"] == pytest.approx(848.8 + 1024.2 + 2255.4 + 1443.7)


def test_the_default_pose_places_the_patella_and_the_tibia():
    knee = read_osim(OSIM)
    np.testing.assert_allclose(knee.frames["patella_r"], [0.053, 0.005, 0.004])
    np.testing.assert_allclose(knee.frames["tibia_proximal_r"], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(knee.frames["tibia_r"], [0.006, 0.0, 0.0])


def test_one_bundle_by_hand_from_the_xml():
    """PT1: its 3-D length straight from the XML's two locations and the patella's default translation."""
    root = ET.parse(OSIM).getroot()
    lig = next(e for e in root.iter("Blankevoort1991Ligament") if e.get("name") == "PT1")
    locs = [np.array([float(v) for v in p.findtext("location").split()]) for p in lig.iter("PathPoint")]
    p_pat = locs[0] + np.array([0.053, 0.005, 0.004])  # pf_tx, pf_ty, pf_tz defaults
    length = float(np.linalg.norm(p_pat - locs[1]))
    slack = float(lig.findtext("slack_length"))
    knee = read_osim(OSIM)
    from kneedyn.osim_import import project_bundle

    com = {"tibia": np.array([0.006, -0.17313251949432718, 0.0]), "patella": np.array([0.053, 0.005, 0.004])}
    p = project_bundle(knee, next(b for b in knee.bundles if b.name == "PT1"), com)
    assert p.length_3d == p.length_straight == pytest.approx(length, rel=1e-12)
    assert p.length_2d == pytest.approx(math.hypot(*(p_pat - locs[1])[:2]), rel=1e-12)
    assert p.strain_ref == pytest.approx(length / slack - 1.0, rel=1e-12)


def test_the_projection_keeps_every_bundles_reference_strain(imported):
    """In the written model, at full extension with the tibia at its default pose, each ligament's
    strain is the file's: L_2D / slack_2D - 1 = L_3D / slack_3D - 1."""
    model = load_preset("lenhart2015-sagittal")
    by_name = {p.name: p for p in imported.projected}
    knee = read_osim(OSIM)
    slack3 = {b.name: b.slack_length for b in knee.bundles}
    c_x, c_y = imported.report["tibia_com_m"]  # the tibia's mass centre in femur_distal_r [m]
    checked = 0
    for lig in model.ligaments:
        p = by_name[lig.name]
        tib = np.array([c_x - lig.tibia[0], -(c_y + lig.tibia[1])])  # the tibia at its default pose, alpha = 180 deg
        length = float(np.hypot(*(np.asarray(lig.femur) - tib)))
        strain_2d = length / lig.slack_length - 1.0
        strain_3d = p.length_3d / slack3[lig.name] - 1.0
        assert strain_2d == pytest.approx(strain_3d, abs=2e-5), lig.name
        assert p.length_2d <= p.length_3d + 1e-12  # a projection never lengthens a straight path
        checked += 1
    assert checked == 56


def test_the_shipped_preset_is_what_the_importer_writes(imported):
    assert preset_path("lenhart2015-sagittal").read_text() == imported.toml


def test_the_profiles_are_fitted_by_the_f_test(imported):
    prof = imported.report["profiles"]
    assert set(prof) == {"femur_profile", "tibia_profile", "patella.trochlea", "patella.profile"}
    for name, d in prof.items():
        assert 2 <= d["degree"] <= 8, name
        assert d["residual_sd_mm"] < 0.15, name  # the sections are smooth: a fit within 0.15 mm
    assert imported.report["femur_reconstructed"] is True  # the femoral cartilage mesh is missing


def test_the_preset_holds_the_file_s_elastic_foundation():
    model = load_preset("lenhart2015-sagittal")
    c = model.patella.contact
    assert c.law.key == "elastic-foundation-log"
    assert c.modulus == 5e6 and c.poisson == 0.45 and c.thickness == pytest.approx(0.006)


def test_the_importer_can_write_a_compliant_tibiofemoral_contact(tmp_path):
    from kneedyn.presets import load_model

    res = import_opensim(OSIM, name="lenhart2015-ef")
    path = tmp_path / "ef.toml"
    path.write_text(res.toml)
    assert load_model(path).contact.law.key == "elastic-foundation-log"


def test_quasi_static_from_extension_to_90_degrees():
    from kneedyn.studies.patella import quasi_static

    t = quasi_static(load_preset("lenhart2015-sagittal"), [0.0, 30.0, 60.0, 90.0], 500.0)
    assert (t["residual"] < 1e-6).all()
    np.testing.assert_allclose(t["flexion"], [0.0, 30.0, 60.0, 90.0], atol=1e-6)
    assert (t["N"] > 0).all() and (t["N_pf"] > 0).all()
    ratio = t["PT_quad_ratio"].to_numpy()
    assert ratio[0] > ratio[-1]  # the tendon carries less of the quadriceps force in flexion
    assert np.all(np.diff(t["PT_angle"].to_numpy()) < 0)  # the tendon turns posteriorly with flexion
    # the sections hold the contacts to 70 deg; at 90 deg the femoral and trochlear contacts lie
    # beyond the fitted points (docs/preset-lenhart2015.md)
    assert t["in_domain"].tolist() == [1, 1, 1, 0]


@pytest.mark.parametrize("case", ["missing", "not-xml", "no-ligaments"])
def test_bad_osim_input(tmp_path, case):
    if case == "missing":
        path, field = tmp_path / "none.osim", "none.osim"
    elif case == "not-xml":
        path, field = tmp_path / "bad.osim", "bad.osim"
        path.write_text("this is not XML")
    else:
        root = ET.parse(OSIM).getroot()
        for parent in root.iter():
            for child in list(parent):
                if child.tag == "Blankevoort1991Ligament":
                    parent.remove(child)
        path, field = tmp_path / "noligs.osim", "ForceSet"
        ET.ElementTree(root).write(path)
    with pytest.raises(InputError) as exc:
        import_opensim(path)
    assert field in exc.value.field
    r = subprocess.run([sys.executable, "-m", "kneedyn.cli", "import-opensim", str(path), "--out", str(tmp_path / "k.toml")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert field in r.stderr
    assert not (tmp_path / "k.toml").exists()


def test_verify_passes_on_the_imported_knee():
    from kneedyn.studies.verify import run_verify

    report = run_verify(load_preset("lenhart2015-sagittal"), quick=True)
    assert [r["passed"] for r in report["cases"]] == [True]
    assert report["cases"][0]["energy_rel"] < 1e-4  # the stored energy at the start is not external work


def test_opensim_computes_the_shipped_path_lengths_and_agrees_with_the_straight_ones_where_nothing_wraps():
    """OpenSim 4.6 (the plugin components stripped) against the XML reading: the same frames."""
    pytest.importorskip("opensim")
    from kneedyn.osim_import import opensim_path_lengths, project_bundle

    lengths = opensim_path_lengths(OSIM)
    shipped = read_path_lengths(DATA / "path-lengths.csv")
    assert set(lengths) == set(shipped)
    for name, value in lengths.items():
        assert value == pytest.approx(shipped[name], rel=1e-9), name
    knee = read_osim(OSIM)
    com = {"tibia": np.zeros(3), "patella": np.zeros(3)}
    unwrapped = [b for b in knee.bundles if not b.wraps]
    assert len(unwrapped) >= 26  # the cruciates and the LCL at least
    for b in unwrapped:
        assert project_bundle(knee, b, com).length_straight == pytest.approx(lengths[b.name], abs=1e-9), b.name


def test_an_anterior_drawer_translates_the_tibia_forward_and_loads_the_acl():
    from kneedyn.studies.patella import drawer

    d = drawer(load_preset("lenhart2015-sagittal"), [20.0, 30.0], 134.0, quadriceps_N=200.0)
    assert (d["in_domain"] == 1).all()
    assert ((d["anterior_translation"] > 0.5e-3) & (d["anterior_translation"] < 10e-3)).all()
    assert ((d["F_ACL"] - d["F_ACL_base"]) > 0.5 * 134.0).all()  # the ACL takes the push
    assert (d["F_PCL"] <= d["F_PCL_base"] + 1e-9).all()  # and the PCL does not


def test_the_reduced_femur_mesh_cuts_like_the_published_one():
    """The shipped femoral subchondral bone keeps only the facets near the two planes the importer
    cuts; its sections there are those of the full mesh (when the published copy is at hand)."""
    from pathlib import Path

    from kneedyn.mesh import Plane, articular_edge, read_stl

    full = Path(__file__).resolve().parents[3] / "shared" / "opensim-jam" / "lenhart2015" / "Geometry" / \
        "lenhart2015-R-femur-subchondral-bone.stl"
    if not full.is_file():
        pytest.skip("the published mesh is not beside the project")
    small, big = read_stl(DATA / "Geometry" / full.name), read_stl(full)
    assert small.shape[0] < 0.25 * big.shape[0]
    for z, side in ((-0.020, "inferior"), (0.004, "anterior")):
        a = articular_edge(small, Plane(2, z), side, points=80)
        b = articular_edge(big, Plane(2, z), side, points=80)
        np.testing.assert_allclose(a.u, b.u, atol=1e-12)
        np.testing.assert_allclose(a.v, b.v, atol=1e-12)


@pytest.mark.parametrize("cmd,out", [("import-opensim", "knee.csv"), ("section-mesh", "points.txt")])
def test_an_output_of_the_wrong_kind_is_refused_before_anything_is_written(tmp_path, cmd, out):
    from typer.testing import CliRunner

    from kneedyn.cli import app

    src = str(DATA / "lenhart2015.osim") if cmd == "import-opensim" else str(next((DATA / "Geometry").iterdir()))
    args = [cmd, src, "--out", str(tmp_path / out)] + (["--plane", "z=0"] if cmd == "section-mesh" else [])
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2 and "--out" in r.output, r.output
    assert not (tmp_path / out).exists()


def test_a_bundle_reads_its_properties_by_the_declarations_opensim_names(tmp_path):
    """The reader takes each Blankevoort1991Ligament property by the name ``Param.osim`` gives;
    a left-out transition strain or damping takes OpenSim's class default, a left-out stiffness is
    refused with a sentence."""
    from kneedyn.osim_import import DEFAULT_DAMPING

    text = Path(OSIM).read_text()
    first = text.index("<Blankevoort1991Ligament")
    end = text.index("</Blankevoort1991Ligament>", first)
    block = re.sub(r"\s*<damping_coefficient>[^<]*</damping_coefficient>", "", text[first:end])
    name = re.search(r'name="([^"]+)"', block).group(1)
    damped = tmp_path / "no-damping.osim"
    damped.write_text(text[:first] + block + text[end:])
    bd = next(b for b in read_osim(damped).bundles if b.name == name)
    assert bd.damping == DEFAULT_DAMPING and "damping_coefficient" in bd.defaults
    stiff = tmp_path / "no-stiffness.osim"
    stiff.write_text(text[:first] + re.sub(r"\s*<linear_stiffness>[^<]*</linear_stiffness>", "", block) + text[end:])
    with pytest.raises(InputError, match=rf"ForceSet\.{name}\.linear_stiffness: this Blankevoort1991Ligament property is missing"):
        read_osim(stiff)
