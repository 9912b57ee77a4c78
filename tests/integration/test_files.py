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


def _saved(result, tmp_path, name="run.csv"):
    f = tmp_path / name
    result.save(f)
    return f


@pytest.mark.parametrize("edit", ["cell", "cut", "nan", "swap"])
def test_an_edited_csv_is_refused_by_its_digest(result, tmp_path, edit):
    f = _saved(result, tmp_path, "t.csv")
    if edit == "cut":
        f.write_bytes(f.read_bytes()[:-10])
    else:
        df = pd.read_csv(f)
        if edit == "cell":
            df.iloc[len(df) // 2, 3] = 9999.0
        elif edit == "nan":
            df.iloc[len(df) // 2, 3] = float("nan")
        else:
            cols = list(df.columns)
            cols[3], cols[4] = cols[4], cols[3]
            df = df[cols]
            df.columns = list(pd.read_csv(f, nrows=0).columns)
        df.to_csv(f, index=False, float_format="%.12g")
    with pytest.raises(kneedyn.InputError, match="bytes are not those its metadata"):
        kneedyn.read_result(f)


def test_an_edited_parquet_is_refused_by_its_digest(result, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    f = _saved(result, tmp_path, "t.parquet")
    tab = pq.read_table(f)
    df = tab.to_pandas()
    df.iloc[3, 2] += 1e-9
    pq.write_table(pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(tab.schema.metadata), f)
    with pytest.raises(kneedyn.InputError, match="values are not those its metadata"):
        kneedyn.read_result(f)


def test_a_table_with_another_runs_metadata_is_refused(result, tmp_path):
    """What a kill between the two renames would leave: a new table beside the old metadata."""
    f = _saved(result, tmp_path)
    other = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.05,
                             dt=5e-4)
    other.save(tmp_path / "other.csv")
    os.replace(tmp_path / "other.csv", f)
    with pytest.raises(kneedyn.InputError, match="bytes are not those"):
        kneedyn.read_result(f)


def _second_replace_fails(monkeypatch):
    """os.replace fails on its second call (the sidecar's rename of a pair); returns the real one."""
    real = os.replace
    calls = []

    def second_fails(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise PermissionError(1, "Operation not permitted", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    return real


def test_a_pair_whose_second_file_cannot_be_written_leaves_the_old_pair(result, tmp_path, monkeypatch):
    f = _saved(result, tmp_path)
    old_csv, old_json = f.read_bytes(), (tmp_path / "run.json").read_bytes()
    short = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.01)
    real = _second_replace_fails(monkeypatch)
    with pytest.raises(WriteError, match="unchanged"):
        short.save(f)
    monkeypatch.setattr(os, "replace", real)
    assert f.read_bytes() == old_csv and (tmp_path / "run.json").read_bytes() == old_json
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json"]  # nothing hidden left behind
    assert len(kneedyn.read_result(f).table) == len(result.table)


def test_a_directory_in_the_way_of_the_metadata_is_refused_before_anything_is_written(result, tmp_path):
    f = _saved(result, tmp_path)
    old = f.read_bytes()
    (tmp_path / "run.json").unlink()
    (tmp_path / "run.json").mkdir()
    with pytest.raises(kneedyn.InputError, match="directory"):
        result.save(f)
    assert f.read_bytes() == old


def test_an_unrelated_json_beside_the_table_is_not_overwritten(result, tmp_path):
    notes = tmp_path / "notes.json"
    notes.write_text('{"my": "notes"}')
    with pytest.raises(kneedyn.InputError, match="not the metadata of a kneedyn table"):
        result.save(tmp_path / "notes.csv")
    assert notes.read_text() == '{"my": "notes"}' and not (tmp_path / "notes.csv").exists()


def test_two_writers_of_one_pair_always_leave_a_matching_pair(tmp_path):
    import threading

    model = kneedyn.load_preset("moeinzadeh1983")
    runs = [kneedyn.simulate(model, force=kneedyn.RectangularPulse(a, 0.05), t_end=0.01) for a in (40.0, 80.0)]
    f = tmp_path / "both.csv"
    for _ in range(15):
        threads = [threading.Thread(target=r.save, args=(f,)) for r in runs]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        back = kneedyn.read_result(f)  # refuses a mismatched pair
        assert back.metadata["loads"]["force"]["amplitude"] in (40.0, 80.0)


def test_sigterm_ends_a_command_like_ctrl_c_and_leaves_no_temporary_file(tmp_path, result):
    """SIGTERM (a batch system's stop, a killed terminal) becomes SystemExit in the CLI, so a write
    under way removes its temporary files (SIGKILL cannot be caught: the digest then refuses a
    mismatched pair)."""
    import signal

    from kneedyn import cli

    before = signal.getsignal(signal.SIGTERM)
    try:
        CliRunner().invoke(app, ["--help"])  # the root callback runs only with a command
        CliRunner().invoke(app, ["run", "--pulse", "none", "--amplitude", "1"])
        assert signal.getsignal(signal.SIGTERM) is cli._terminate
    finally:
        signal.signal(signal.SIGTERM, before)
    f = tmp_path / "run.csv"

    def killed_mid_write(*args, **kwargs):
        cli._terminate(signal.SIGTERM, None)

    import kneedyn.atomic as atomic

    real = atomic._directory_lock
    atomic._directory_lock = killed_mid_write  # the signal arrives between the temporary files and the renames
    try:
        with pytest.raises(SystemExit) as exc:
            result.save(f)
    finally:
        atomic._directory_lock = real
    assert exc.value.code == 143
    assert not list(tmp_path.iterdir())


def test_a_pair_is_replaced_and_rolled_back_without_hard_links(result, tmp_path, monkeypatch):
    """On a file system without hard links the old files are kept by copies (a failed second
    rename still puts the first file back)."""
    f = _saved(result, tmp_path)
    old_csv = f.read_bytes()

    def no_links(src, dst):
        raise OSError(95, "Operation not supported", str(dst))

    monkeypatch.setattr(os, "link", no_links)
    short = kneedyn.simulate(kneedyn.load_preset("moeinzadeh1983"), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.01)
    real = _second_replace_fails(monkeypatch)
    with pytest.raises(WriteError):
        short.save(f)
    monkeypatch.setattr(os, "replace", real)
    assert f.read_bytes() == old_csv
    short.save(f)  # and a plain replacement works
    assert len(kneedyn.read_result(f).table) == len(short.table)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json"]


def test_the_csv_writer_gives_pandas_bytes(result):
    """``csv_bytes`` formats numeric columns itself (no pandas on a run's path); its bytes are
    those of ``DataFrame.to_csv`` for a run's table and for the values that format differently
    (NaN as an empty cell, inf, -0.0, integers, booleans, tiny and huge numbers)."""
    import numpy as np

    from kneedyn.solve.result import csv_bytes

    cols = {c: result.column(c) for c in result.column_names}
    frame = pd.DataFrame(cols)
    for fmt in ("%.12g", "%.6g"):
        assert csv_bytes(cols, fmt) == frame.to_csv(index=False, float_format=fmt, lineterminator="\n").encode()
    odd = {"x": np.array([np.nan, np.inf, -np.inf, -0.0, 1e-300, 1.5e300, 1.0, 2.0 / 3.0]),
           "n": np.arange(-4, 4, dtype=np.int64), "b": np.array([True, False] * 4)}
    assert csv_bytes(odd, "%.12g") == pd.DataFrame(odd).to_csv(index=False, float_format="%.12g", lineterminator="\n").encode()
    assert csv_bytes({"x": np.array([])}, "%.12g") == b"x\n" == pd.DataFrame({"x": []}).to_csv(index=False).encode()
    text = pd.DataFrame({"case": ["a,b", "c"], "v": [1.0, 2.0]})  # strings: pandas writes them (quoting)
    assert csv_bytes(text, "%.6g") == text.to_csv(index=False, float_format="%.6g", lineterminator="\n").encode()


def test_a_result_is_read_by_column_before_its_table_is_built(result, tmp_path):
    """A run's result keeps its columns as arrays until ``table`` is asked for; once built, the
    DataFrame is the table (an edit to it is what ``save`` writes)."""
    from kneedyn import simulate
    from kneedyn.presets import load_preset
    from kneedyn.model.loads import RectangularPulse

    r = simulate(load_preset("moeinzadeh1983"), force=RectangularPulse(60.0, 0.05), t_end=0.02)
    assert r._frame is None and r.rows == len(r.column("time")) == 201
    a = r.save(tmp_path / "a.csv").read_bytes()
    assert r._frame is None  # saving a CSV did not build the DataFrame
    assert list(r.table.columns) == r.column_names and (r.table["flexion"].to_numpy() == r.column("flexion")).all()
    assert r.save(tmp_path / "b.csv").read_bytes() == a  # the same bytes from the DataFrame
    r.table["flexion"] = 0.0
    assert (r.column("flexion") == 0.0).all() and r.save(tmp_path / "c.csv").read_bytes() != a
