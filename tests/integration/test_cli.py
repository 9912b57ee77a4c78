"""The kneedyn command: output, files, exit codes."""

import subprocess
import sys

import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.cli import app

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, list(args))


@pytest.mark.parametrize("pulse", ["rect", "expsine"])
def test_run_prints_summary_and_writes_series(tmp_path, pulse):
    out = tmp_path / f"{pulse}.parquet"
    res = invoke("run", "--preset", "moeinzadeh1983", "--pulse", pulse, "--amplitude", "60", "--duration", "0.05",
                 "--t-end", "0.3", "--out", str(out))
    assert res.exit_code == 0, res.output
    for word in ("peak F_AC", "peak F_PC", "peak contact force", "flexion at end", "stopped because"):
        assert word in res.output
    r = kneedyn.read_result(out)
    assert len(r.table) == 3001 and r.metadata["loads"]["force"]["shape"] == pulse


def test_table_pulse(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("t,F\n0,0\n0.02,100\n0.04,0\n")
    res = invoke("run", "--pulse", "table", "--pulse-file", str(f), "--t-end", "0.1", "--out", str(tmp_path / "r.csv"))
    assert res.exit_code == 0, res.output
    assert kneedyn.read_result(tmp_path / "r.csv").metadata["loads"]["force"]["shape"] == "table"


def test_user_model_file(tmp_path):
    from kneedyn.presets import preset_path

    text = preset_path("moeinzadeh1983").read_text().replace("value = 2.2,", "value = 3.4,")
    f = tmp_path / "my.toml"
    f.write_text(text)
    res = invoke("run", "--model", str(f), "--t-end", "0.05", "--out", str(tmp_path / "r.csv"))
    assert res.exit_code == 0, res.output
    assert kneedyn.read_result(tmp_path / "r.csv").metadata["model"]["tibia"]["mass_kg"] == 3.4


@pytest.mark.parametrize("args,needle", [
    (["--preset", "nope"], "unknown preset 'nope'"),
    (["--duration", "0"], "--duration: the pulse duration must be a finite number > 0 s"),
    (["--pulse", "table"], "--pulse-file"),
    (["--dt", "-1"], "dt: the time step must be a finite number > 0 s"),
    (["--out", "r.txt"], "must end in .csv, .parquet or .mot"),
])
def test_bad_input_is_one_sentence_and_exit_2(args, needle):
    res = invoke("run", *args)
    assert res.exit_code == 2
    assert needle in res.output
    assert "Traceback" not in res.output


def test_bad_model_file_field(tmp_path):
    from kneedyn.presets import preset_path

    f = tmp_path / "bad.toml"
    f.write_text(preset_path("moeinzadeh1983").read_text().replace("stiffness = { value = 30e6", "stifness = { value = 30e6"))
    res = invoke("run", "--model", str(f))
    assert res.exit_code == 2
    assert "ligaments.AC.stifness: unknown field" in res.output


def test_domain_exit_keeps_rows_and_says_so(tmp_path):
    out = tmp_path / "r.csv"
    res = invoke("run", "--t-end", "0.6", "--out", str(out))  # the tibial contact leaves its domain at 0.51 s
    assert res.exit_code == 0
    assert "left the tibial profile's domain" in res.output
    r = kneedyn.read_result(out)
    assert r.metadata["status"] == "TIBIA_DOMAIN" and len(r.table) > 5000


def test_failed_run_keeps_rows_and_exits_1(tmp_path):
    out = tmp_path / "r.csv"
    res = invoke("run", "--unilateral", "--out", str(out))  # the contact pulls at t = 0.0358 s
    assert res.exit_code == 1
    assert "would have to pull" in res.output and "Traceback" not in res.output
    r = kneedyn.read_result(out)
    assert r.metadata["status"] == "CONTACT_TENSION"
    # the kept rows are those before the first step whose contact force is negative, found here
    # by the bilateral run of the same case
    bilateral = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05)).table
    first_negative = int((bilateral["N"] < 0).to_numpy().argmax())
    assert first_negative > 0 and len(r.table) == first_negative and (r.table["N"] >= 0).all()


def test_installed_entry_point_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "kneedyn.cli", "run", "--amplitude", "nan"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "amplitude" in proc.stderr and "Traceback" not in proc.stderr


def test_animate_writes_a_gif_and_snapshots(tmp_path):
    from PIL import Image

    run = tmp_path / "r.parquet"
    assert invoke("run", "--t-end", "0.02", "--out", str(run)).exit_code == 0
    gif, png = tmp_path / "knee.gif", tmp_path / "poses.png"
    res = invoke("animate", str(run), "--out", str(gif), "--slow-motion", "50", "--snapshot", str(png))
    assert res.exit_code == 0, res.output
    with Image.open(gif) as im:
        assert im.n_frames >= 15
    assert png.stat().st_size > 20_000
    assert invoke("animate", str(run), "--out", str(tmp_path / "k.mp4")).exit_code == 2


def test_model_round_trips_through_result_metadata(paper_model):
    r = kneedyn.simulate(paper_model, t_end=0.001)
    assert kneedyn.KneeModel.from_dict(r.metadata["model"]) == paper_model


def test_opensim_mot_export(tmp_path):
    f = tmp_path / "run.mot"
    assert invoke("run", "--t-end", "0.05", "--out", str(f)).exit_code == 0
    lines = f.read_text().splitlines()
    end = lines.index("endheader")
    header = dict(l.split("=", 1) for l in lines[1:end] if "=" in l and " " not in l)
    assert header["inDegrees"] == "yes" and header["version"] == "1"
    cols = lines[end + 1].split("\t")
    assert cols[:4] == ["time", "alpha", "x0", "y0"] and "knee_angle" in cols and "AC_force" in cols
    assert int(header["nColumns"]) == len(cols)
    rows = lines[end + 2:]
    assert int(header["nRows"]) == len(rows) == 501
    first = dict(zip(cols, map(float, rows[0].split("\t"))))
    assert round(-first["knee_angle"], 2) == 54.79  # the paper's printed starting flexion (p. 258), sign flipped
    import math

    alpha = kneedyn.load_preset("moeinzadeh1983").start_pose()[2]
    assert first["knee_angle"] == pytest.approx(180.0 - math.degrees(alpha), abs=1e-7)  # written with 10 digits
    assert first["alpha"] == pytest.approx(math.degrees(alpha), abs=1e-7)  # the exported model's coordinate
    assert any("knee_angle = -flexion" in l for l in lines[:end])


def test_run_plot_has_four_panels(tmp_path):
    import matplotlib.image as mpimg

    from kneedyn.plots.run import run_figure

    png = tmp_path / "run.png"
    res = invoke("run", "--t-end", "0.3", "--plot", str(png))
    assert res.exit_code == 0, res.output
    assert mpimg.imread(png).shape[0] > 500
    fig = run_figure(kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.3))
    assert [a.get_title()[:3] for a in fig.axes] == ["(a)", "(b)", "(c)", "(d)"]
    assert invoke("run", "--plot", str(tmp_path / "x.gif")).exit_code == 2


def test_version():
    from importlib.metadata import version

    res = invoke("--version")
    assert res.exit_code == 0 and res.output.strip() == f"kneedyn {kneedyn.__version__}"
    assert version("kneedyn") == kneedyn.__version__  # the installed metadata is read from kneedyn/_version.py


def test_a_run_to_csv_and_help_import_no_more_than_they_need(tmp_path):
    """``kneedyn --help`` imports nothing numerical; ``kneedyn run --out x.csv`` imports no
    pandas or pyarrow (a quarter of a warm run's time was their import; docs/performance.md)."""
    code = ("import sys\nfrom kneedyn.cli import main\nsys.argv = sys.argv[:1] + sys.argv[1:]\ntry:\n    main()\n"
            "except SystemExit:\n    pass\nprint(sorted(m for m in ('numpy', 'numba', 'scipy', 'pandas', 'pyarrow') if m in sys.modules), "
            "file=sys.stderr)")
    def loaded(*args):
        r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600)
        return r.stderr.strip().splitlines()[-1]
    import typer.main

    assert loaded("--help") == "[]"
    for command in typer.main.get_command(app).commands:
        assert loaded(command, "--help") == "[]", command
    assert loaded("run", "--t-end", "0.01", "--out", str(tmp_path / "r.csv")) == "['numba', 'numpy', 'scipy']"
    assert (tmp_path / "r.csv").is_file() and (tmp_path / "r.json").is_file()
