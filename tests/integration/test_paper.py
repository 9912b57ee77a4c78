"""kneedyn paper: every case, valid figures with the expected panels, computed verdicts."""

import xml.etree.ElementTree as ET

import matplotlib.image as mpimg
import pytest

import kneedyn
from kneedyn.studies.paper import paper_cases, run_cases, statements
from kneedyn.studies.report import write_paper

EXPECTED_PANELS = {"knee": 3, "fig3": 2, "fig4": 2, "fig5": 4, "fig6": 2, "fig7": 2}


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory, paper_model):
    out = tmp_path_factory.mktemp("paper")
    return write_paper(paper_model, out)


def test_every_paper_case_is_run(paper_out):
    assert set(paper_out["results"]) == set(paper_cases())
    assert len(paper_cases()) == 16
    for cid, r in paper_out["results"].items():
        assert r.ok, (cid, r.message)


@pytest.mark.parametrize("name", list(EXPECTED_PANELS))
def test_figures_are_valid_images_with_their_panels(paper_out, name):
    out = paper_out["out"]
    img = mpimg.imread(out / f"{name}.png")
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 600
    assert img.std() > 0.05  # not blank
    root = ET.parse(out / f"{name}.svg").getroot()
    assert root.tag.endswith("svg")
    panels = [p for p in paper_out["figures"][name]["panels"] if not p.startswith("joint close-up")]
    assert len(panels) == EXPECTED_PANELS[name]
    assert [p[:3] for p in panels] == ["(a)", "(b)", "(c)", "(d)"][: len(panels)]


def test_reports_are_written_and_self_contained(paper_out):
    out = paper_out["out"]
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for claim in (r.claim for r in paper_out["statements"]):
        assert claim in md
    assert html.count("data:image/png;base64,") == len(EXPECTED_PANELS)
    assert "src='http" not in html and 'src="http' not in html
    for status in ("transcribed", "reconstructed", "assumed", "reading"):
        assert status in md and status in html
    assert "Moeinzadeh MH, Engin AE, Akkas N (1983)" in md
    from kneedyn.solve.result import read_metadata

    meta = read_metadata(out / "cases.csv")
    assert meta["version"] == kneedyn.__version__ and meta["solver"]["dt_s"] == 1e-4
    assert meta["model"]["tibia"]["mass_kg"] == 2.2


def test_starting_configuration_and_ligament_statements_hold(paper_out):
    by_claim = {r.claim: r for r in paper_out["statements"]}
    start = next(r for c, r in by_claim.items() if c.startswith("Starting contact"))
    assert start.verdict is True
    elong = next(r for c, r in by_claim.items() if "elongate" in c)
    assert elong.verdict is True


def test_verdicts_are_computed_from_the_data(paper_model):
    """Weaken the ACL: the 'AC force substantially higher' verdict must flip."""
    lig = {l.name: l for l in paper_model.ligaments}
    import dataclasses

    weak = paper_model.replace(ligaments=tuple(dataclasses.replace(l, stiffness=0.5e6) if l.name == "AC" else l
                                               for l in paper_model.ligaments))
    assert lig["AC"].stiffness == 30e6
    rows = {r.claim: r for r in statements(weak, run_cases(weak))}
    ac = next(r for c, r in rows.items() if "AC force is substantially higher" in c)
    assert ac.verdict is False


def test_paper_command_writes_everything(tmp_path):
    from typer.testing import CliRunner

    from kneedyn.cli import app

    res = CliRunner().invoke(app, ["paper", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "predictions reproduced" in res.output and "1 of 1 calibration targets met" in res.output
    for f in ("report.md", "report.html", "report.json", "cases.csv", *(f"{n}.{e}" for n in EXPECTED_PANELS for e in ("png", "svg"))):
        assert (tmp_path / f).is_file(), f
