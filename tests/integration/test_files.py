"""Files: atomic writes, plain CSV tables with JSON sidecars, readers that refuse damaged tables."""

from __future__ import annotations

import os

import pandas as pd
import pytest
from typer.testing import CliRunner

import kneedyn
from kneedyn.atomic import WriteError, write_with
from kneedyn.cli import app


@pytest.fixture(scope="module")
def result():
    return kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.05)


def test_a_result_csv_is_a_plain_table_with_a_json_sidecar(result, tmp_path):
    f = tmp_path / "run.csv"
    result.save(f)
    plain = pd.read_csv(f)  # any tool, no options
    assert list(plain.columns) == list(result.table.columns) and len(plain) == len(result.table)
    assert (tmp_path / "run.json").is_file()
    back = kneedyn.read_result(f)
    assert back.metadata["model"] == result.metadata["model"]
    assert back.metadata["table"]["rows"] == len(result.table)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_truncated_table_is_refused(result, tmp_path, suffix):
    f = tmp_path / f"run{suffix}"
    result.save(f)
    if suffix == ".csv":
        lines = f.read_text().splitlines(keepends=True)
        f.write_text("".join(lines[: len(lines) // 2]))
        match = "truncated"
    else:
        f.write_bytes(f.read_bytes()[: os.path.getsize(f) // 2])
        match = "Parquet"
    with pytest.raises(kneedyn.InputError, match=match):
        kneedyn.read_result(f)


def test_a_failed_write_leaves_the_old_file(tmp_path):
    f = tmp_path / "keep.txt"
    f.write_text("old contents")

    def failing(tmp):
        tmp.write_text("half of the new")
        raise OSError(28, "No space left on device")

    with pytest.raises(WriteError, match="No space left on device"):
        write_with(f, failing)
    assert f.read_text() == "old contents"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]  # no temporary file left behind


def test_an_unwritable_output_is_one_sentence_and_exit_2(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores the mode: take a path under a file instead
            target = tmp_path / "a-file"
            target.write_text("")
            out = target / "run.csv"
        else:
            out = ro / "run.csv"
        r = CliRunner().invoke(app, ["run", "--t-end", "0.01", "--out", str(out)])
    finally:
        ro.chmod(0o700)
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and "cannot write" in r.output


def test_reading_a_file_that_is_not_a_run_result(tmp_path):
    f = tmp_path / "other.parquet"
    pd.DataFrame({"a": [1.0, 2.0]}).to_parquet(f)
    with pytest.raises(kneedyn.InputError, match="not a kneedyn file"):
        kneedyn.read_result(f)
    with pytest.raises(kneedyn.InputError, match="directory"):
        kneedyn.read_result(tmp_path)


def test_paper_into_a_path_under_a_file_is_one_sentence(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    r = CliRunner().invoke(app, ["paper", "--out", str(blocker / "paper-out")])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and "a-file" in r.output
