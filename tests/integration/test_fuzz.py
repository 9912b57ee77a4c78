"""A fuzz test that stays (issue 13): mutated model files, CLI arguments and load tables.

For every generated input, ``kneedyn run`` must exit with 0, 1 or 2, never print a traceback,
name the field or file in its error, and leave no half-written file. Hypothesis generates the
mutations: a value replaced by another type or an extreme number, a key removed or added (a
typo), the file re-encoded, an argument given a wrong value. The default profile keeps it to
seconds for `make test`; ``KNEEDYN_FUZZ_EXAMPLES=300 pytest tests/integration/test_fuzz.py``
(``make fuzz``, about 2 s per case here) runs a larger one. The number of cases run is printed
with ``-s``. Measured: 40 + 40 + 40 cases in 3 s; a 300-case profile (963 cases) found one
false alarm of this test's own check and no traceback, lost file or unnamed error.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from kneedyn.cli import app
from kneedyn.model.contact import ContactLaw
from kneedyn.presets import preset_path

EXAMPLES = int(os.environ.get("KNEEDYN_FUZZ_EXAMPLES", "40"))
PAPER = tomllib.loads(preset_path("moeinzadeh1983").read_text())
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
COUNT = {"model": 0, "args": 0, "table": 0, "loads": 0, "contact": 0, "names": 0, "bytes": 0, "sizes": 0, "options": 0,
         "api": 0, "kills": 0}


def _paths(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))


PATHS = list(_paths(PAPER))
WEIRD = st.one_of(st.none(), st.booleans(), st.text(max_size=6), st.integers(-10**6, 10**6),
                  st.floats(allow_nan=True, allow_infinity=True), st.lists(st.floats(-1e3, 1e3), max_size=6),
                  st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


def _toml_value(v):
    if v is None:
        return None
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items() if x is not None) + "}"
    raise TypeError(v)


def _dump(d, prefix=""):
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict) and not ("value" in v):
            tables.append((k, v))
        elif (tv := _toml_value(v)) is not None:
            lines.append(f'"{k}" = {tv}')
    out = "\n".join(lines) + "\n"
    for k, v in tables:
        name = f"{prefix}.{k}" if prefix else f'"{k}"'
        out += f"\n[{name}]\n" + _dump(v, name)
    return out


def _check(result, written: list):
    # 3 is the CLI's net for an unexpected error (a bug): never acceptable here
    assert result.exit_code in (0, 1, 2), (result.exit_code, result.output)
    text = result.output
    assert "Traceback" not in text, text
    if result.exit_code == 2:
        assert ("error:" in text or "Error:" in text) and len(text.strip()) > 10, text
    for f in written:
        assert not any(p.name.startswith(f".{f.name}.") for p in f.parent.iterdir()), "a temporary file was left"


PATELLA = tomllib.loads(preset_path("knee-with-patella").read_text())
PATELLA_PATHS = [p for p in _paths(PATELLA) if p[0] in ("patella", "solver")]


@SETTINGS
@given(data=st.data())
def test_mutated_model_files(tmp_path_factory, data):
    _mutated_model_file(tmp_path_factory, data, PAPER, PATHS)


@SETTINGS
@given(data=st.data())
def test_mutated_patella_sections(tmp_path_factory, data):
    """The same for the three-body preset's [patella] and [solver] sections."""
    _mutated_model_file(tmp_path_factory, data, PATELLA, PATELLA_PATHS)


def _mutated_model_file(tmp_path_factory, data, base, paths):
    d = copy.deepcopy(base)
    path = data.draw(st.sampled_from(paths))
    node = d
    for k in path[:-1]:
        node = node[k]
    action = data.draw(st.sampled_from(["replace", "remove", "typo", "encoding"]))
    if action == "replace":
        node[path[-1]] = data.draw(WEIRD)
    elif action == "remove":
        node.pop(path[-1])
    elif action == "typo":
        node[path[-1] + data.draw(st.sampled_from(["x", "_", "s"]))] = node.pop(path[-1])
    text = _dump(d)
    tmp = tmp_path_factory.mktemp("fuzz")
    f = tmp / "model.toml"
    if action == "encoding":
        f.write_bytes(text.encode("utf-16"))
    else:
        f.write_text(text)
    out = tmp / "run.parquet"
    r = CliRunner().invoke(app, ["run", "--model", str(f), "--t-end", "0.01", "--out", str(out)])
    COUNT["model"] += 1
    _check(r, [out])
    if r.exit_code == 2:  # "error: <file or field>: <sentence>"
        import re

        where = re.search(r"error: (.+?): \S", r.output)
        sections = {*d, *base, "gravity", "loads", "model", "quadriceps"}  # the mutated file's own (maybe misspelt) sections too
        assert where and (where.group(1) in str(f) or where.group(1).split(".")[0] in sections), r.output


OPTIONS = {"--amplitude": st.floats(allow_nan=True, allow_infinity=True), "--duration": st.floats(allow_nan=True),
           "--dt": st.floats(-1.0, 1.0), "--t-end": st.floats(-1.0, 2.0), "--stop-flexion": st.floats(-200, 200),
           "--pulse": st.sampled_from(["rect", "expsine", "table", "none", "sine", ""]),
           "--moment-amplitude": st.floats(-1e3, 1e3), "--preset": st.text(max_size=8)}


@SETTINGS
@given(opts=st.dictionaries(st.sampled_from(sorted(OPTIONS)), st.just(None), min_size=1, max_size=3), data=st.data())
def test_mutated_cli_arguments(tmp_path_factory, opts, data):
    args = ["run", "--t-end", "0.01"]
    for k in opts:
        v = data.draw(OPTIONS[k])
        args += [k, repr(v) if isinstance(v, float) else str(v)]
    out = tmp_path_factory.mktemp("fuzz") / "run.csv"
    args += ["--out", str(out)]
    r = CliRunner().invoke(app, args)
    COUNT["args"] += 1
    _check(r, [out])


@SETTINGS
@given(rows=st.lists(st.tuples(st.one_of(st.floats(-1, 1), st.text(max_size=3)), st.one_of(st.floats(-1e3, 1e3), st.text(max_size=3))),
                     max_size=6),
       sep=st.sampled_from([",", ";", "\t", " "]))
def test_mutated_load_tables(tmp_path_factory, rows, sep):
    f = tmp_path_factory.mktemp("fuzz") / "pulse.csv"
    f.write_text("time,force\n" + "\n".join(sep.join(map(str, r)) for r in rows) + "\n")
    r = CliRunner().invoke(app, ["run", "--pulse", "table", "--pulse-file", str(f), "--t-end", "0.01"])
    COUNT["table"] += 1
    _check(r, [])
    if r.exit_code == 2:
        assert "pulse.csv" in r.output


# ---------------------------------------------------------------- the surfaces of issue 29

#: column and element names a user's load or ligament could take by accident
NAMES = st.one_of(st.sampled_from(["flexion", "N", "F_AC", "time", "F_ext", "M_ext", "ext", "PT", "quad", "F#1", "a,b",
                                   "x\ny", "KE", "W_ext", "xc", "alpha", "ok_name", "F_quad", "1abc", ""]),
                  st.text(max_size=5))
LOAD_VALUES = {"name": NAMES, "body": st.sampled_from(["tibia", "patella", "femur", 3]),
               "kind": st.sampled_from(["force", "moment", "line", "torque"]),
               "shape": st.sampled_from(["rect", "expsine", "table", "none"]),
               "amplitude": st.floats(allow_nan=True, allow_infinity=True), "duration": st.floats(-1, 1),
               "start": st.floats(-1, 1), "direction": st.lists(st.floats(-2, 2), max_size=3),
               "point": st.lists(st.floats(-0.1, 0.1), max_size=3), "tibia": st.lists(st.floats(-0.1, 0.1), max_size=3),
               "femur": st.lists(st.floats(-0.1, 0.1), max_size=3), "file": st.text(max_size=4)}


def _loads_toml(entries) -> str:
    out = ""
    for e in entries:
        out += "[[loads]]\n" + "".join(f'{k} = {_toml_value(v)}\n' for k, v in e.items() if _toml_value(v) is not None)
    return out


@SETTINGS
@given(entries=st.lists(st.fixed_dictionaries({"name": NAMES, "amplitude": st.floats(-500, 500),
                                               "duration": st.floats(0.001, 0.05)},
                                              optional={k: v for k, v in LOAD_VALUES.items()
                                                        if k not in ("name", "amplitude", "duration")}),
                      min_size=1, max_size=2),
       preset=st.sampled_from(["moeinzadeh1983", "knee-with-patella"]))
def test_mutated_loads_files(tmp_path_factory, entries, preset):
    """``--loads`` files: any body (a patella on a model without one), kind, shape, geometry, name."""
    tmp = tmp_path_factory.mktemp("fuzz")
    f = tmp / "loads.toml"
    f.write_text(_loads_toml(entries))
    out = tmp / "run.csv"
    r = CliRunner().invoke(app, ["run", "--preset", preset, "--loads", str(f), "--t-end", "0.005", "--out", str(out)])
    COUNT["loads"] += 1
    _check(r, [out])
    if r.exit_code == 0 and out.exists():
        from kneedyn import read_result

        read_result(out)  # what was written reads back


CONTACT_KEYS = {"stiffness": st.floats(-1e12, 1e30), "exponent": st.floats(-2, 3), "dissipation": st.floats(-1, 10),
                "restitution": st.floats(-0.5, 1.5), "modulus": st.floats(-1e6, 1e8), "poisson": st.floats(-0.1, 0.6),
                "thickness": st.floats(-0.01, 0.01), "width": st.floats(-0.01, 0.05), "damping": st.floats(-10, 1e4)}


@SETTINGS
@given(law=st.sampled_from([m.key for m in ContactLaw] + ["glue"]),  # every registered law, and one that is not
       keys=st.dictionaries(st.sampled_from(sorted(CONTACT_KEYS)), st.just(None), max_size=4), data=st.data())
def test_contact_keys_per_law(tmp_path_factory, law, keys, data):
    """Every law with any subset of the contact keys: a key the law ignores is an error, never silent."""
    from kneedyn.model.contact import TibiofemoralContact

    d = copy.deepcopy(PAPER)
    section = {"law": law}
    for k in keys:
        v = data.draw(CONTACT_KEYS[k])
        section[k] = v if k == "exponent" else {"value": v, "unit": _unit(k, law), "status": "assumed", "source": "fuzz"}
    d["contact"] = section
    tmp = tmp_path_factory.mktemp("fuzz")
    f = tmp / "model.toml"
    f.write_text(_dump(d))
    r = CliRunner().invoke(app, ["run", "--model", str(f), "--t-end", "0.002"])
    COUNT["contact"] += 1
    _check(r, [])
    known = {m.key: m for m in ContactLaw}
    if law in known and r.exit_code == 0:
        takes = TibiofemoralContact.PARAMETERS[known[law]]
        assert set(keys) <= set(takes), (law, keys, r.output)


def _unit(key: str, law: str) -> str:
    if law == "kelvin-voigt" and key == "stiffness":
        return "N/m"
    return {"stiffness": "N/m^1.5", "dissipation": "s/m", "restitution": "1", "modulus": "Pa", "poisson": "1",
            "thickness": "m", "width": "m", "damping": "N s/m"}[key]


@SETTINGS
@given(name=NAMES, where=st.sampled_from(["load", "bundle", "ligament"]))
def test_names_that_collide_with_columns(tmp_path_factory, name, where):
    """A name that would make two columns alike, or one a CSV cannot hold, is refused."""
    import kneedyn

    m = kneedyn.load_preset("moeinzadeh1983")
    COUNT["names"] += 1
    try:
        if where == "load":
            loads = [kneedyn.BodyLoad(name, kneedyn.RectangularPulse(10.0, 0.01))]
        else:
            lig = m.ligaments[0]
            changed = dataclasses.replace(lig, **({"bundle": name} if where == "bundle" else {"name": name}))
            m = m.replace(ligaments=(changed, *m.ligaments[1:]))
            loads = []
        r = kneedyn.simulate(m, loads=loads, t_end=0.002)
    except kneedyn.InputError:
        return
    cols = list(r.table.columns)
    assert len(cols) == len(set(cols)), cols
    out = tmp_path_factory.mktemp("fuzz") / "n.csv"
    r.save(out)
    back = kneedyn.read_result(out)
    assert list(back.table.columns) == cols


@SETTINGS
@given(data=st.binary(max_size=64), kind=st.sampled_from(["pulse", "loads", "points", "model", "study"]))
def test_files_of_any_bytes(tmp_path_factory, data, kind):
    """Non-UTF-8 and binary pulse tables, loads files, point files, model and study files."""
    tmp = tmp_path_factory.mktemp("fuzz")
    f = tmp / ("in.toml" if kind in ("loads", "model", "study") else "in.csv")
    f.write_bytes(data + b"\xff\xfe\x00")
    args = {"pulse": ["run", "--pulse", "table", "--pulse-file", str(f), "--t-end", "0.002"],
            "loads": ["run", "--loads", str(f), "--t-end", "0.002"], "points": ["fit-profile", str(f)],
            "model": ["run", "--model", str(f)], "study": ["sweep", str(f), "--out", str(tmp / "s")]}[kind]
    r = CliRunner().invoke(app, args)
    COUNT["bytes"] += 1
    _check(r, [])
    assert r.exit_code == 2, r.output


SIZES = st.sampled_from(["0:1e12:1e-6", "0:90:0", "1e308:-1e308:-1e300", "nan", "", ",", "0", "-5", "inf", "1:2:0.5",
                         "0:1e6:1e-3", "5,", "1e-300"])


@SETTINGS
@given(cmd=st.sampled_from(["quasi-static", "kick-amplitudes", "kick-durations"]), text=SIZES)
def test_sizes_that_would_exhaust_memory(tmp_path_factory, cmd, text):
    """List options are bounded before anything is allocated; empty and zero lists refused."""
    out = tmp_path_factory.mktemp("fuzz") / "t.csv"
    option = {"quasi-static": "--flexion", "kick-amplitudes": "--amplitudes", "kick-durations": "--durations"}[cmd]
    r = CliRunner().invoke(app, [cmd.split("-")[0] if cmd != "quasi-static" else cmd, option, text, "--out", str(out)])
    COUNT["sizes"] += 1
    _check(r, [out])
    assert r.exit_code != 0 or len(text.split(",")) < 20, r.output


RUN_OPTIONS = {"--pulse": st.sampled_from(["rect", "expsine", "table", "none"]), "--amplitude": st.floats(-100, 100),
               "--duration": st.floats(-1, 0.1), "--moment-amplitude": st.floats(-5, 5), "--moment-duration": st.floats(-3, 0.1),
               "--quadriceps-amplitude": st.floats(-500, 500), "--quadriceps-duration": st.floats(-5, 0.2),
               "--quadriceps-pulse": st.sampled_from(["rect", "expsine", "table"]), "--tol": st.floats(1e-32, 1e-3),
               "--output-dt": st.floats(-1, 0.01), "--max-step": st.floats(-1, 0.01)}


@SETTINGS
@given(opts=st.dictionaries(st.sampled_from(sorted(RUN_OPTIONS)), st.just(None), min_size=1, max_size=3),
       adaptive=st.booleans(), data=st.data())
def test_options_without_effect(tmp_path_factory, opts, adaptive, data):
    """An option that would do nothing is refused, never silently dropped."""
    args = ["run", "--preset", "knee-with-patella", "--t-end", "0.002"] + (["--adaptive"] if adaptive else [])
    values = {}
    for k in opts:
        values[k] = v = data.draw(RUN_OPTIONS[k])
        args += [k, repr(v) if isinstance(v, float) else str(v)]
    r = CliRunner().invoke(app, args)
    COUNT["options"] += 1
    _check(r, [])
    if r.exit_code == 0:
        idle = (("--moment-duration" in values and values.get("--moment-amplitude", 0.0) == 0.0)
                or (any(k in values for k in ("--quadriceps-duration", "--quadriceps-pulse"))
                    and "--quadriceps-amplitude" not in values)
                or (values.get("--pulse") in ("none", "table") and ("--amplitude" in values or "--duration" in values)))
        assert not idle, args


@SETTINGS
@given(body=st.one_of(st.integers(-3, 6), st.floats(0, 2), st.just(True), st.text(max_size=2)),
       kind=st.integers(-1, 4), direction=st.one_of(st.none(), st.lists(st.floats(-2, 2), max_size=3)),
       t_end=st.one_of(st.floats(-1, 0.01), st.text(max_size=3), st.none()),
       preset=st.sampled_from(["moeinzadeh1983", "knee-with-patella"]))
def test_api_loads_and_settings(body, kind, direction, t_end, preset):
    """Loads built through the Python API reach the compiled kernels only with valid indices."""
    import kneedyn

    COUNT["api"] += 1
    m = kneedyn.load_preset(preset)
    try:
        ld = kneedyn.BodyLoad("x", kneedyn.RectangularPulse(5.0, 0.001), kind=kind, body=body,
                              **({"direction": direction} if direction is not None else {}))
        r = kneedyn.simulate(m, loads=[ld], t_end=t_end if t_end is not None else 0.002, throw=False)
    except kneedyn.KneedynError:
        return
    assert len(r.table) >= 1


@SETTINGS
@given(fail_at=st.integers(1, 2), errno=st.sampled_from([1, 13, 21, 28]))
def test_a_write_that_fails_between_the_files_of_a_pair(tmp_path_factory, fail_at, errno):
    """What a kill or a full disk between the two renames of a CSV and its sidecar leaves: the
    old pair, or a pair the reader refuses, never a mismatched pair read as good."""
    import kneedyn
    from kneedyn.atomic import WriteError

    first, second = _runs()
    tmp = tmp_path_factory.mktemp("fuzz")
    f = tmp / "run.csv"
    first.save(f)
    real = os.replace
    calls = []

    def failing(src, dst):
        calls.append(dst)
        if len(calls) == fail_at:
            raise OSError(errno, os.strerror(errno), str(dst))
        return real(src, dst)

    COUNT["kills"] += 1
    os.replace = failing
    try:
        with pytest.raises(WriteError):
            second.save(f)
    finally:
        os.replace = real
    back = kneedyn.read_result(f)
    assert len(back.table) == len(first.table)
    assert not [p for p in tmp.iterdir() if p.name.startswith(".")], list(tmp.iterdir())


@functools.cache
def _runs():
    import kneedyn

    m = kneedyn.load_preset("moeinzadeh1983")
    return (kneedyn.simulate(m, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.004),
            kneedyn.simulate(m, force=kneedyn.RectangularPulse(30.0, 0.05), t_end=0.002))


@pytest.fixture(scope="module", autouse=True)
def report_count():
    yield
    print(f"\nfuzz: {COUNT} generated cases")
