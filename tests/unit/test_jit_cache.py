"""The Numba cache guard (kneedyn._jit): a physics edit is picked up, any other edit keeps the cache.

The end-to-end test works on a copy of the package in a temporary directory, with its own
``NUMBA_CACHE_DIR``, in child processes (each a fresh interpreter, as a user's next command is):
it compiles one small kernel (the ligaments' strain energy, :func:`strain_energy_history`), then
edits the CLI and checks that the kernel loads from the cache (without importing Numba's
lowering registries, which only a compile needs), then edits the law's energy in
``model/ligaments.py`` and checks that the result changes (a stale kernel would return the old
value).
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kneedyn
from kneedyn import _jit

PKG = Path(kneedyn.__file__).resolve().parent

CHILD = """
import json, sys, numpy as np, kneedyn
from kneedyn.model.assembly import build_system, strain_energy_history
from kneedyn.simulate import model_elements
S = build_system(model_elements(kneedyn.load_preset("moeinzadeh1983")))
lengths = np.ascontiguousarray(np.array([[f.slack_length * 1.05 for f in model_elements(kneedyn.load_preset("moeinzadeh1983")).forces]]))
u = float(strain_energy_history(S, lengths)[0])
st = strain_energy_history.stats
print(json.dumps({"file": kneedyn.__file__, "u": u, "hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values()),
                  "registries": "numba.np.arraymath" in sys.modules}))
"""


def _compiled_modules() -> list[str]:
    """The package's modules that define compiled functions (they import ``_jit``)."""
    out = []
    for p in sorted(PKG.rglob("*.py")):
        tree = ast.parse(p.read_bytes())
        if any(isinstance(n, ast.ImportFrom) and (n.module or "").endswith("_jit") for n in ast.walk(tree)):
            parts = p.relative_to(PKG).with_suffix("").parts
            out.append(".".join(("kneedyn", *parts)))
    return out


def test_no_compiled_module_depends_on_the_cli_studies_plots_presets_or_the_notice():
    modules = _compiled_modules()
    assert "kneedyn.solve.newmark" in modules and "kneedyn.model.ligaments" in modules
    for m in modules:
        deps = {p.relative_to(PKG).as_posix() for p in _jit.dependencies(m)}
        assert m.split(".")[-1] + ".py" in {Path(d).name for d in deps}
        bad = {d for d in deps if d in ("cli.py", "_notice.py") or d.split("/")[0] in ("studies", "plots", "presets")}
        assert not bad, f"{m} would be recompiled after an edit to {sorted(bad)}"
    stepper = {p.relative_to(PKG).as_posix() for p in _jit.dependencies("kneedyn.solve.newmark")}
    assert {"model/ligaments.py", "model/contact.py", "model/assembly.py", "solve/status.py"} <= stepper


def _run_child(root: Path, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, cwd=root, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_cli_edit_keeps_the_cache_and_a_law_edit_is_picked_up(tmp_path):
    root = tmp_path / "src"
    shutil.copytree(PKG, root / "kneedyn", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "numba-cache"
    first = _run_child(root, cache)
    assert Path(first["file"]).resolve().is_relative_to(root.resolve())  # the copy ran, not the installed package
    assert first["misses"] >= 1 and first["u"] > 0.0

    cli = root / "kneedyn" / "cli.py"
    cli.write_text(cli.read_text() + "\n# an edit that holds no compiled code\n")
    second = _run_child(root, cache)
    assert second["u"] == first["u"]
    assert second["misses"] == 0 and second["hits"] >= 1, second  # loaded, not compiled
    # the compile imported Numba's lowering registries; the load did without them (_jit._FunctionCache)
    assert first["registries"] and not second["registries"]

    law = root / "kneedyn" / "model" / "ligaments.py"
    text = law.read_text()
    old = "        return par[m, 0] * stretch * stretch * stretch / 3.0\n"
    assert old in text
    law.write_text(text.replace(old, "        return 2.0 * par[m, 0] * stretch * stretch * stretch / 3.0\n"))
    third = _run_child(root, cache)
    assert third["misses"] >= 1
    assert third["u"] == 2.0 * first["u"]  # the edited law ran: a stale kernel would return first["u"]


def test_a_first_compile_is_announced_once_and_a_warm_call_is_not(capsys, monkeypatch):
    """The user is told (issue 26): with the announcement on (the ``kneedyn`` command sets
    KNEEDYN_COMPILE_NOTICE=1), a call that will compile prints one line with the time to expect;
    a compiled function, or the API without the variable, prints nothing."""
    import numba

    from kneedyn import _notice

    f = numba.njit(lambda x: x + 1.0)  # no cache: compiling is certain
    monkeypatch.delenv(_notice.ANNOUNCE_ENV, raising=False)
    with _notice.compile_notice(f, "quiet kind"):
        pass
    assert capsys.readouterr().err == ""
    monkeypatch.setenv(_notice.ANNOUNCE_ENV, "1")
    monkeypatch.setitem(_notice.COMPILE_ESTIMATE_S, "test kind", 42)
    assert _notice.needs_compile(f)
    with _notice.compile_notice(f, "test kind"):
        f(1.0)
    err = capsys.readouterr().err
    assert "compiling the test kind solver for this machine, once: about 42 s" in err and err.count("\n") == 1
    assert not _notice.needs_compile(f)
    with _notice.compile_notice(f, "another kind"):  # compiled now: nothing to say
        f(2.0)
    assert capsys.readouterr().err == ""
    g = numba.njit(lambda x: x - 1.0)  # a lazy function the compiled kernel would call, not compiled yet
    with _notice.compile_notice(f, "events kind", (g,)):  # the lazy code alone: its own estimate
        g(1.0)
    err = capsys.readouterr().err
    assert f"compiling the events kind solver for this machine, once: about {_notice.LAZY_ESTIMATE_S} s" in err


def test_a_run_builds_its_work_space_inside_the_announcement(monkeypatch):
    """The work space's kernel (``new_work``) compiles with the stepper's on an empty cache: the
    fixed and the adaptive run build it inside :class:`~kneedyn._notice.compile_notice`, so the
    line comes before every compile the run starts (it came after ``new_work``'s, about 2 s). For
    a run with contact events the announcement is asked about their code too (lazy functions,
    which the kernel's call compiles: inside it)."""
    import contextlib
    import importlib

    from kneedyn.solve import adaptive, newmark

    sim = importlib.import_module("kneedyn.simulate")  # the module (the package's ``simulate`` is its function)

    inside = []
    calls = []
    asked = []
    original = sim.new_work

    @contextlib.contextmanager
    def notice(kernel, kind, lazy=()):
        inside.append((kind, lazy))
        asked.append(lazy)
        try:
            yield
        finally:
            inside.pop()

    def recorded(*args):
        calls.append(tuple(k for k, _ in inside))
        return original(*args)

    monkeypatch.setattr(sim, "compile_notice", notice)
    monkeypatch.setattr(sim, "new_work", recorded)
    pulse = kneedyn.RectangularPulse(60.0, 0.05)
    for preset in ("moeinzadeh1983", "moeinzadeh1983-unilateral"):
        for settings in (sim.SolverSettings(t_end=0.002), sim.SolverSettings(t_end=0.002, adaptive=True)):
            sim.integrate(kneedyn.load_preset(preset), pulse, settings=settings)
    assert calls == [("fixed",), ("adaptive",), ("fixed, with contact events",), ("adaptive, with contact events",)]
    assert asked == [(), (), newmark.EVENT_CODE, adaptive.EVENT_CODE]


def test_kneedyn_compiles_without_the_loop_vectorizer_at_level_1_and_gives_the_settings_back():
    """``_jit._Compiler`` turns LLVM's loop vectorizer off and its optimization level to 1 for the
    length of a kneedyn compile, functions compiled within it included, and restores the
    process's own settings after it, so other Numba code keeps them (docs/performance.md,
    "Session 14" and "Session 18")."""
    from numba import njit
    from numba.core import compiler, config

    seen = []

    class Probe(compiler.Compiler):  # records the settings while a function compiles
        def _compile_core(self):
            seen.append((config.LOOP_VECTORIZE, int(config.OPT)))
            return super()._compile_core()

    @njit(pipeline_class=Probe)
    def inner(x):
        return x + 1

    @njit(pipeline_class=_jit._Compiler)
    def outer(x):
        return inner(x) * 2

    before = config.LOOP_VECTORIZE, config.OPT
    try:
        config.LOOP_VECTORIZE, config.OPT = 1, config._OptLevel(3)
        assert outer(1) == 4
        assert seen == [(0, 1)]  # inner compiled within outer's compile: no vectorizer, level 1
        assert config.LOOP_VECTORIZE == 1 and config.OPT == 3 and isinstance(config.OPT, config._OptLevel)  # given back

        @njit(pipeline_class=Probe)
        def alone(x):
            return x - 1

        assert alone(1) == 0 and seen == [(0, 1), (1, 3)]  # Numba code of the process's own keeps its settings
    finally:
        config.LOOP_VECTORIZE, config.OPT = before


def test_the_quick_compile_flags_are_numbas_flags_to_every_comparison():
    """``_jit._Flags`` (the flags of a kneedyn compile) builds ``values()`` from a table of the
    defaults: the same dictionary as Numba's option-by-option one, so the same hash and equality
    both ways, whether options are set or left at their defaults; and a kneedyn compile runs
    under them."""
    from numba import njit
    from numba.core import compiler
    from numba.core.targetconfig import ConfigStack

    plain = compiler.Flags()
    assert _jit._Flags(plain).values() == compiler.Flags.values(plain)
    plain.nrt = True
    plain.error_model = "numpy"
    plain.no_cpython_wrapper = True
    quick = _jit._Flags(plain)
    assert quick.values() == compiler.Flags.values(plain) == compiler.Flags.values(quick)
    assert quick == plain and plain == quick and hash(quick) == hash(plain)
    other = compiler.Flags(plain)
    other.error_model = "python"
    assert quick != other and other != quick

    seen = []

    class Probe(_jit._Compiler):
        def _compile_core(self):
            seen.append(type(self.state.flags))
            return super()._compile_core()

    @njit(pipeline_class=Probe)
    def f(x):
        return x

    assert f(2) == 2
    assert seen[0] is _jit._Flags
    assert ConfigStack.top_or_none() is None  # nothing left on the stack


LINKED_CHILD = """
import json, sys, numpy as np
from kneedyn import _jit
from tests.unit import linked_kernels as k
x = np.linspace(0.0, 1.0, 5)
kernel = getattr(k, sys.argv[1])
value = float(kernel(x))
(cres,) = k.weighted_sum.overloads.values()
engine = cres.library.codegen._engine
print(json.dumps({"value": value, "linked": isinstance(cres.library, _jit._LinkedLibrary),
                  "callee_runnable": engine.is_symbol_defined(cres.fndesc.mangled_name),
                  "kernel_runnable": engine.is_symbol_defined(next(iter(kernel.overloads.values())).fndesc.mangled_name),
                  "callee_hits": sum(k.weighted_sum.stats.cache_hits.values())}))
"""


def _child(cache: Path | None, script: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """A fresh interpreter running ``script`` with ``args``, this checkout's package and tests
    importable, with the Numba cache ``cache`` (None: the package's own)."""
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(PKG.parent)]))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    return subprocess.run([sys.executable, "-c", script, *args], env=env, capture_output=True, text=True, cwd=root,
                          timeout=timeout)


def _children(cache: Path, script: str, args: tuple[str, ...]) -> list[dict]:
    """The JSON line each fresh interpreter running ``script`` with one of ``args`` printed, one
    after the other, all with the Numba cache ``cache`` (:func:`_child`)."""
    out = []
    for arg in args:
        done = _child(cache, script, arg)
        assert done.returncode == 0, done.stderr[-2000:]
        out.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return out


def test_a_function_only_compiled_code_calls_emits_no_machine_code_and_its_cached_ir_links(tmp_path):
    """The callee's library (_jit._LinkedLibrary) has no symbol in Numba's execution engine (no
    machine code: its callers link its IR), the kernel's has; a second process loads the callee's
    cached IR and links it into another kernel, which gives the Python function's value."""
    first, second = _children(tmp_path, LINKED_CHILD, ("first_kernel", "second_kernel"))
    from tests.unit import linked_kernels as k

    x = np.linspace(0.0, 1.0, 5)
    assert first["value"] == k.weighted_sum.py_func(x, 2.0) + 1.0
    assert second["value"] == 3.0 * k.weighted_sum.py_func(x, 0.5)
    assert first["linked"] and not first["callee_runnable"] and first["kernel_runnable"]
    assert first["callee_hits"] == 0 and second["callee_hits"] >= 1  # compiled, then loaded from the cache
    assert second["linked"] and not second["callee_runnable"] and second["kernel_runnable"]


PROGRAM_CHILD = """
import json, sys, numpy as np
from kneedyn import _jit
from tests.unit import linked_kernels as k
x = np.linspace(0.0, 1.0, 5)
value = float(k.first_kernel(x))
(cres,) = k.first_kernel.overloads.values()
out = {"value": value, "hits": sum(k.first_kernel.stats.cache_hits.values()),
       "program": isinstance(cres.library, _jit._ProgramLibrary), "ir_parsed": cres.library._shared_module is not None}
if sys.argv[1] == "link":  # third_kernel compiles here, linking first_kernel's library
    out["third"] = float(k.third_kernel(x))
    out["ir_parsed_after_link"] = cres.library._shared_module is not None
print(json.dumps(out))
"""


def test_a_kernel_loaded_from_the_cache_parses_its_ir_only_when_a_compile_links_it(tmp_path):
    """A function Python calls (_jit._ProgramLibrary) loads from the cache as machine code alone and
    runs; its IR, cached beside it for callers compiled later, is parsed when one is (a kernel
    calling it, compiled in that process), which then gives the Python functions' value."""
    # compiles and caches first_kernel; loads it, then compiles third_kernel
    compiled, loaded = _children(tmp_path, PROGRAM_CHILD, ("call", "link"))
    from tests.unit import linked_kernels as k

    x = np.linspace(0.0, 1.0, 5)
    expected = k.weighted_sum.py_func(x, 2.0) + 1.0
    assert compiled["value"] == loaded["value"] == expected
    assert loaded["third"] == 2.0 * expected
    assert compiled["hits"] == 0 and loaded["hits"] >= 1
    assert compiled["program"] and loaded["program"]
    assert not loaded["ir_parsed"] and loaded["ir_parsed_after_link"]


COLD_CHILD = """
import json, sys, numpy as np
from kneedyn import _jit
from tests.unit import linked_kernels as k
x = np.linspace(0.0, 1.0, 5)
if sys.argv[1] == "stale":  # other compiles first: a cold_sum compiled now has another symbol
    k.first_kernel(x)
value = float(k.cold_kernel(x))
(cold,) = k.cold_sum.overloads.values()
(kernel,) = k.cold_kernel.overloads.values()
symbol = cold.fndesc.mangled_name
out = {"value": value, "symbol": symbol, "cold": isinstance(cold.library, _jit._ColdLibrary),
       "runnable": cold.library.codegen._engine.is_symbol_defined(symbol),
       "kernel_hits": sum(k.cold_kernel.stats.cache_hits.values()), "cold_hits": sum(k.cold_sum.stats.cache_hits.values())}
if sys.argv[1] == "compile":  # the kernel's code only declares the cold function's symbol
    out["kernel_defines"] = [not f.is_declaration for f in kernel.library._final_module.functions if f.name == symbol]
print(json.dumps(out))
"""


def test_a_cold_function_is_emitted_once_and_its_callers_cache_loads_it_first(tmp_path):
    """A cold function (_jit.jit_cold) has machine code of its own, which its caller calls by its
    symbol: the caller's code declares the symbol and does not define it. A second process loads
    the caller from the cache and the cold function before it. A third, whose cold function is
    compiled again (its cache files deleted, other compiles first: a new symbol), finds the
    caller's cached code stale and compiles it again. Each gives the Python functions' value."""
    compiled, loaded = _children(tmp_path, COLD_CHILD, ("compile", "load"))
    for f in tmp_path.rglob("linked_kernels.cold_sum-*"):
        f.unlink()
    (stale,) = _children(tmp_path, COLD_CHILD, ("stale",))
    from tests.unit import linked_kernels as k

    x = np.linspace(0.0, 1.0, 5)
    expected = k.cold_sum.py_func(x, 2.0) - 1.0
    assert compiled["value"] == loaded["value"] == stale["value"] == expected
    assert all(r["cold"] and r["runnable"] for r in (compiled, loaded, stale))
    assert compiled["kernel_defines"] == [False]  # declared, not linked in
    assert compiled["kernel_hits"] == compiled["cold_hits"] == 0
    assert loaded["kernel_hits"] == 1 and loaded["cold_hits"] == 1 and loaded["symbol"] == compiled["symbol"]
    assert stale["symbol"] != compiled["symbol"] and stale["cold_hits"] == 0 and stale["kernel_hits"] == 0


LAYOUT_CHILD = """
import json, sys, numpy as np
from kneedyn import _jit
from tests.unit import linked_kernels as k
if sys.argv[1] == "upgraded":  # a kneedyn whose cache layout is the next one: the entries on disk are older
    _jit._CacheImpl._loaders = {kind.replace(f"-{_jit._LAYOUT}", f"-{_jit._LAYOUT + 1}"): load
                                for kind, load in _jit._CacheImpl._loaders.items()}
x = np.linspace(0.0, 1.0, 5)
print(json.dumps({"value": float(k.first_kernel(x)), "hits": sum(k.first_kernel.stats.cache_hits.values()),
                  "misses": sum(k.first_kernel.stats.cache_misses.values())}))
"""


def test_a_cache_entry_of_an_earlier_layout_compiles_again(tmp_path):
    """kneedyn's own entries in Numba's cache carry their layout (_jit._LAYOUT) in their kind: an
    entry an earlier kneedyn wrote, for code the guard does not cover (the tests' kernels, a
    user's), is a cache miss that compiles again, not a misread that crashes."""
    compiled, loaded, upgraded = _children(tmp_path, LAYOUT_CHILD, ("same", "same", "upgraded"))
    from tests.unit import linked_kernels as k

    x = np.linspace(0.0, 1.0, 5)
    assert compiled["value"] == loaded["value"] == upgraded["value"] == k.weighted_sum.py_func(x, 2.0) + 1.0
    assert (compiled["hits"], loaded["hits"], upgraded["hits"]) == (0, 1, 0)
    assert upgraded["misses"] == 1


def test_a_kernels_cold_callee_must_be_the_code_it_was_compiled_against():
    """_jit._load_needs, which a cached kernel's load runs first: its cold callee as recorded
    loads; the same symbol with other machine code (an edit the guard does not see from the
    caller), or a module that does not import under the recorded name (a script run as
    ``__main__``), makes the kernel's entry stale (a cache miss) rather than linking or raising."""
    from tests.unit import linked_kernels as k

    k.cold_kernel(np.linspace(0.0, 1.0, 5))
    (cold,) = k.cold_sum.overloads.values()
    symbol = cold.fndesc.mangled_name
    module, qualname, args, digest = _jit._COLD_SYMBOLS[symbol]
    assert digest == cold.library.digest and len(digest) == 64
    _jit._load_needs(([(symbol, module, qualname, args, digest)], []))  # as recorded: loads
    for need in [(symbol, module, qualname, args, "0" * 64), (symbol, "__mp_main__", qualname, args, digest),
                 (symbol, module, "no_such_function", args, digest), (symbol + "x", module, qualname, args, digest)]:
        with pytest.raises(_jit._StaleCache):
            _jit._load_needs(([need], []))


LAZY_CHILD = """
import json, sys, numpy as np
from kneedyn import _jit
from tests.unit import linked_kernels as k
x = np.linspace(0.0, 1.0, 5)
out = {"without": float(k.lazy_kernel(x, False))}  # compiles (or loads) the kernel, not lazy_cubes
cold = k.lazy_cubes.dispatcher
out["compiled_with_kernel"] = bool(cold.overloads)
(slot,) = [name for name, need in _jit._LAZY_SLOTS.items() if need[1] == "lazy_cubes"]
out["recorded_return"] = str(_jit._LAZY_SLOTS[slot][3])
out["slot_before"] = _jit._slot(slot).value
out["with"] = float(k.lazy_kernel(x, True))  # the first call of the branch compiles (or loads) lazy_cubes
out["bound"] = bool(_jit._slot(slot).value)
out["compiled_by_call"] = bool(cold.overloads)
out["kernel_hits"] = sum(k.lazy_kernel.stats.cache_hits.values())
out["lazy_hits"] = sum(cold.stats.cache_hits.values())
print(json.dumps(out))
"""


def test_a_lazy_function_compiles_only_when_bound_and_its_callers_call_it_through_its_slot(tmp_path):
    """A lazy function (_jit.jit_lazy) is not compiled with its caller: the caller's code reads its
    address from a slot, null until the branch first calls it, when the code calls back into
    Python, which compiles it and fills the slot (_jit._resolve); it gives the Python function's
    value. A second process loads both from the cache (the slot has the same name there) and binds
    the cached lazy function."""
    compiled, loaded = _children(tmp_path, LAZY_CHILD, ("compile", "load"))
    from tests.unit import linked_kernels as k

    x = np.linspace(0.0, 1.0, 5)
    for r in (compiled, loaded):
        assert r["without"] == 2.0 and r["with"] == k.lazy_cubes.py_func(x, 3.0) + 2.0
        assert not r["compiled_with_kernel"] and not r["slot_before"] and r["recorded_return"] == "float64"
        assert r["bound"] and r["compiled_by_call"]
    assert (compiled["kernel_hits"], compiled["lazy_hits"]) == (0, 0)
    assert (loaded["kernel_hits"], loaded["lazy_hits"]) == (1, 1)


MISDECLARED_CHILD = """
import numpy as np
from kneedyn import _jit
from kneedyn.solve import newmark
from tests.unit import linked_kernels as k
x = np.linspace(0.0, 1.0, 5)
assert k.misdeclared_kernel(x, False) == 0
try:
    k.misdeclared_kernel(x, True)
except RuntimeError as e:
    print("RUNTIME", e)
cold = k.misdeclared.dispatcher
for attempt in range(2):  # the second fails at once: no compile again
    try:
        newmark.call_kernel(k.misdeclared_kernel, x, True)
    except TypeError as e:
        print("TYPE", attempt, sum(cold.stats.cache_misses.values()), e)
newmark.call_kernel(k.misdeclared_kernel, x, True)
"""


def test_a_lazy_function_that_returns_another_type_than_declared_is_refused_when_bound(tmp_path):
    """Its callers were typed with the declared return type: the bind refuses the function rather
    than letting them read a value of another layout. The call raises a RuntimeError that says so;
    newmark.call_kernel, through which kneedyn calls its kernels, raises the refusal itself, naming
    the declaration."""
    done = _child(tmp_path, MISDECLARED_CHILD)
    assert done.returncode != 0
    assert "RUNTIME misdeclared could not be compiled (kneedyn._jit.raise_bind_error raises why)" in done.stdout
    assert "TypeError: misdeclared is declared to return int64 but returns float64" in done.stderr
    message = "misdeclared is declared to return int64 but returns float64: correct its jit_lazy declaration"
    assert f"TYPE 0 1 {message}" in done.stdout and f"TYPE 1 1 {message}" in done.stdout


EVENTS_CHILD = """
import json, kneedyn
from kneedyn import _jit
from kneedyn.simulate import SolverSettings, integrate
from kneedyn.solve import adaptive, newmark
lazy = newmark.EVENT_CODE + adaptive.EVENT_CODE
pulse = kneedyn.RectangularPulse(180.0, 0.05)
for settings in (SolverSettings(t_end=0.05), SolverSettings(t_end=0.05, adaptive=True)):
    integrate(kneedyn.load_preset("moeinzadeh1983"), pulse, settings=settings)
out = {"paper": [bool(f.dispatcher.overloads) for f in lazy], "slots": len(_jit._LAZY_SLOTS),
       "bound": [bool(_jit._slot(n).value) for n in _jit._LAZY_SLOTS]}
runs = [integrate(kneedyn.load_preset("moeinzadeh1983-unilateral"), pulse, settings=s)
        for s in (SolverSettings(t_end=0.05), SolverSettings(t_end=0.05, adaptive=True))]
out["unilateral"] = [bool(f.dispatcher.overloads) for f in lazy]
out["bound_after"] = [bool(_jit._slot(n).value) for n in _jit._LAZY_SLOTS]
out["events"] = [len(r.events) for r in runs]
print(json.dumps(out))
"""


def test_a_model_without_contact_events_never_compiles_their_code_and_one_with_them_binds_it():
    """The steppers call the contact events' code (newmark.EVENT_CODE, adaptive.EVENT_CODE) as
    lazy functions: the paper's knee runs fixed and adaptive steps without compiling or loading
    any of it (their slots stay null), the rigid-unilateral knee binds it and has its events. Runs
    in a child process with the package's own cache (warm after the suite's first runs)."""
    done = _child(None, EVENTS_CHILD, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert not any(out["paper"]) and out["slots"] >= 4 and not any(out["bound"])
    assert all(out["unilateral"]) and all(out["bound_after"])
    assert all(n > 0 for n in out["events"])


PASS_CHILD = """
import json, numpy as np
from tests.unit import linked_kernels as k
x, z = np.array([5.0, 6.0, 7.0]), np.array([2.0, 1.0])
print(json.dumps({"copy": k.copy_then_inline(x, False), "reassign": k.reassign_then_inline(x, z, False),
                  "loop": k.loop_then_inline(x, z)}))
"""


def test_an_inlined_call_passes_a_variable_only_while_its_slot_holds_the_value(tmp_path):
    """A call to a function LLVM inlines passes a borrowed argument as the caller's own variable
    (_jit._PassedByPointer), not a copy, only when the variable's slot still holds the value at
    the call: a value loaded statements before (``y = x``, then x's slot cleared at its last use)
    is copied. Each kernel gives the Python functions' value: the first returned -1.0 when the
    cleared slot was passed; the others pass a slot that holds the value (a loop's variable,
    stored again after the call) or a reassigned variable's."""
    (got,) = _children(tmp_path, PASS_CHILD, ("compile",))  # compiled afresh, in an empty cache
    from tests.unit import linked_kernels as k

    x, z = np.array([5.0, 6.0, 7.0]), np.array([2.0, 1.0])
    f = k.first_plus_length.py_func
    assert got["copy"] == f(x) == 8.0
    assert got["reassign"] == f(x) + 10.0 * f(z)
    assert got["loop"] == f(x) + 2.0 * f(z)


def test_a_kernels_lazy_callee_must_still_be_the_function_it_was_compiled_against():
    """_jit._load_needs for a cached kernel's lazy callee, looked up without compiling it: as
    recorded it registers the slot; a function no longer lazy (moved: another object under the
    name), declared with another return type or another number of arguments, or gone, makes the
    kernel's entry stale (a cache miss, compiled again) rather than a kernel whose every run fails
    at its bind."""
    from numba.core import types as nbt

    from tests.unit import linked_kernels as k

    k.lazy_kernel(np.linspace(0.0, 1.0, 5), False)
    (name,) = [n for n, need in _jit._LAZY_SLOTS.items() if need[1] == "lazy_cubes"]
    module, qualname, args, returns = _jit._LAZY_SLOTS[name]
    _jit._load_needs(([], [(name, module, qualname, args, returns)]))  # as recorded
    for need in [(name, module, "cold_sum", args, returns), (name, module, qualname, args, nbt.int64),
                 (name, module, qualname, args[:1], returns), (name, module, "no_such_function", args, returns),
                 (name, "no_such_module_here", qualname, args, returns)]:
        with pytest.raises(_jit._StaleCache):
            _jit._load_needs(([], [need]))
