"""The code's structure keeps the traps of issue 30 out: laws are chosen by membership, never by
the order of their enum values."""

from __future__ import annotations

import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "kneedyn"

#: a law code compared with < or >: ``law < ContactLaw.X``, ``S.ct_law[k] >= ...``, ``fe_law[m] > ...``
ORDER = re.compile(r"\b(?:law|ct_law\[[^\]]+\]|fe_law\[[^\]]+\]|ld_kind\[[^\]]+\]|ld_shape\[[^\]]+\])\s*(?:<|>)")


def test_no_law_is_chosen_by_the_order_of_the_enum_values():
    hits = []
    for f in SRC.rglob("*.py"):
        for n, line in enumerate(f.read_text().splitlines(), 1):
            if ORDER.search(line.split("#", 1)[0]):
                hits.append(f"{f.relative_to(SRC)}:{n}: {line.strip()}")
    assert not hits, "compare law codes by membership (is_elastic, is_damped, ==):\n" + "\n".join(hits)


def test_the_order_scan_finds_an_order_comparison():
    assert ORDER.search("    if law < ContactLaw.ELASTIC_FOUNDATION:")
    assert ORDER.search("elif S.ct_law[k] >= ContactLaw.ELASTIC_FOUNDATION:")
    assert not ORDER.search("if law == ContactLaw.HERTZ or is_foundation(law):")


def test_a_law_added_after_the_others_falls_into_no_other_branch():
    """Every contact law is in exactly one family of the dispatch (rigid, unilateral, elastic, damped)."""
    from kneedyn.model.contact import ContactLaw, is_damped, is_elastic

    for law in ContactLaw:
        families = [law == ContactLaw.RIGID, law == ContactLaw.RIGID_UNILATERAL, is_elastic.py_func(int(law)),
                    is_damped.py_func(int(law))]
        assert sum(bool(f) for f in families) == 1, law


def _fields_read(func, var: str) -> list[str]:
    import inspect

    src = inspect.getsource(func.py_func)
    body = src[src.index("return "):]
    return re.findall(rf"\b{var}\.(\w+)", body)


def test_the_positional_field_lists_follow_the_named_tuples():
    """``system_row`` rebuilds System by position: two fields of one type swapped there would
    compile and run silently wrong. ``borrowed``, ``borrowed_work`` and ``borrowed_state`` keep
    no list of fields: they are the one intrinsic that borrows every field of any named tuple,
    in its own order (``borrowed_array``), and a borrowed system has the plain one's fields, each
    array of the same dtype and dimensions. ``new_work`` and ``new_run_state`` build them by
    position: their arguments must be as many as the fields, each of its field's kind."""
    import numba
    import numpy as np

    import kneedyn
    from kneedyn._jit import BorrowedArray, BorrowedTuple, call_type
    from kneedyn.model.assembly import (RunState, System, borrowed, borrowed_array, borrowed_state, build_system,
                                        system_row)
    from kneedyn.solve.newmark import Work, borrowed_work, new_work
    from tests.element_cases import paper_elements

    assert borrowed is borrowed_state is borrowed_work is borrowed_array
    assert _fields_read(system_row, "B") == list(System._fields)
    el = paper_elements(kneedyn.load_preset("moeinzadeh1983"))
    S = build_system(el)
    W = new_work(S, el.start_vector(), len(el.forces), len(el.loads))
    assert isinstance(W.state, RunState)
    assert W.state.ct_open.dtype == np.int64 and W.state.ct_mem.dtype == np.float64
    assert W.z.shape == W.zs.shape == (S.kind.shape[0],) and W.ga.shape == (4,)
    for value, cls in ((S, System), (W, Work), (W.state, RunState)):
        plain = numba.typeof(value)
        lent = call_type(plain, borrow=True)
        assert isinstance(lent, BorrowedTuple) and lent.instance_class is cls and lent.fields == cls._fields
        for p, b in zip(plain, lent):
            if isinstance(p, numba.types.Array):
                assert isinstance(b, BorrowedArray) and (b.dtype, b.ndim) == (p.dtype, p.ndim)
            elif isinstance(p, numba.types.BaseNamedTuple):
                assert isinstance(b, BorrowedTuple) and b.instance_class is p.instance_class
            else:
                assert b == p


def _defined_names() -> set[str]:
    """Every name the package defines (functions, classes, assignments, fields, tuple
    assignments) and every string literal it holds (column names, keys)."""
    names: set[str] = set()
    for f in [*SRC.rglob("*.py"), *(SRC.parents[1] / "tests").rglob("*.py")]:
        text = f.read_text()
        names.update(re.findall(r"\bdef (\w+)", text))
        names.update(re.findall(r"\bclass (\w+)", text))
        names.update(re.findall(r"^\s*(\w+)\s*[:=]", text, flags=re.M))
        for group in re.findall(r"^\s*(\w+(?:\s*,\s*\w+)+)\s*=", text, flags=re.M):
            names.update(p.strip() for p in group.split(","))
        names.update(re.findall(r"[\"'](\w+)[\"']", text))
    return names


def test_every_function_docs_extending_names_exists():
    """docs/extending.md names functions, classes, fields and constants in backticks: each one
    must exist in the package (the page once named five functions that had been renamed)."""
    doc = (SRC.parents[1] / "docs" / "extending.md").read_text()
    known = _defined_names()
    missing = []
    for token in re.findall(r"`([^`\n]+)`", doc):
        token = re.sub(r"\(.*\)$", "", token.strip())
        if "/" in token or " " in token or token.endswith(".py") or not re.fullmatch(r"[A-Za-z_][\w.]*", token):
            continue  # a path, a file, a formula or an expression
        parts = token.split(".")
        if len(parts) == 1 and "_" not in token and token[:1].islower():
            continue  # a plain word (key, kind): not a name to check
        missing += [p for p in parts if p not in known]
    for block in re.findall(r"```\n(.*?)```", doc, flags=re.S):  # the pipeline sketch: its snake_case names
        block = re.sub(r"\S*/\S*|\S+\.py", " ", block)
        missing += [w for w in re.findall(r"\b[a-z]\w*_\w+\b", block) if w not in known]
    assert not missing, f"docs/extending.md names what does not exist: {sorted(set(missing))}"


def test_a_pairs_parameter_row_is_read_by_its_named_slots():
    """``S.ct_par[k, 0]`` is a restitution for one law and a stiffness for another: the code reads
    the row through the PAR_* slots of kneedyn.model.contact."""
    bare = re.compile(r"ct_par\[[^\]]*,\s*\d+\s*\]")
    hits = [f"{f.relative_to(SRC)}:{n}" for f in SRC.rglob("*.py")
            for n, line in enumerate(f.read_text().splitlines(), 1) if bare.search(line)]
    assert not hits, hits


def test_the_result_layer_knows_no_element_group_by_name():
    """The result table, the summaries and the facade take a model's derived outputs from
    ``Elements.outputs`` (the patella's: ``PatellaOutputs``), not from its element or column names."""
    knee_names = re.compile(r"""["'](?:patellofemoral|F_quad|N_pf|PT|xp|theta_p)["']""")
    hits = []
    for rel in ("solve/result.py", "simulate.py", "solve/summary.py", "solve/newmark.py", "solve/adaptive.py"):
        for n, line in enumerate((SRC / rel).read_text().splitlines(), 1):
            if knee_names.search(line.split("#", 1)[0]):
                hits.append(f"{rel}:{n}: {line.strip()}")
    assert not hits, "an element group's outputs belong in Elements.outputs:\n" + "\n".join(hits)


#: the places that once listed a law's parameters by name (issue 30): they read the declaration now
DECLARATION_READERS = ("presets/__init__.py", "model/knee.py", "model/patella.py", "osim_export.py", "studies/parameters.py",
                       "studies/report.py", "studies/sweep.py", "studies/study.py", "studies/calibrate.py")


def _law_parameter_names() -> set[str]:
    from kneedyn.model.contact import ContactLaw
    from kneedyn.model.ligaments import TENDON_REFERENCES, LigamentLaw

    declared = [p for law in ContactLaw for p in law.parameters]
    declared += [p for law in LigamentLaw for p in (*law.parameters, *law.references)] + list(TENDON_REFERENCES)
    return {n for p in declared for n in (p.name, p.file_key, p.record_key)}


def test_no_law_parameter_is_named_outside_its_declaration():
    """A law's parameter names (and file and record keys) appear as a string literal only in its
    declaration (model/ligaments.py, model/contact.py): a place that spelt one out would not
    follow a parameter added, renamed or removed there."""
    literal = re.compile(r"""["']([A-Za-z_]+)["']""")
    names = _law_parameter_names()
    hits = []
    for rel in DECLARATION_READERS:
        for n, line in enumerate((SRC / rel).read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            hits += [f"{rel}:{n}: {w!r}" for w in literal.findall(code) if w in names]
    assert not hits, "read the law's declaration (LigamentLaw.parameters, ContactLaw.parameters):\n" + "\n".join(hits)


def test_the_literal_scan_finds_a_parameter_name():
    assert "transition_strain" in _law_parameter_names() and "dissipation_s_per_m" in _law_parameter_names()
    assert re.findall(r"""["']([A-Za-z_]+)["']""", 'kw = {"damping": 0.0}') == ["damping"]


def test_the_model_modules_import_each_other_one_way():
    """No cycle among the model's modules (model/knee.py and model/patella.py once imported each
    other), lazy imports included: each layer can be read, and changed, without the one above it."""
    from kneedyn._jit import _imports

    modules = [f"kneedyn.model.{f.stem}" for f in (SRC / "model").glob("*.py") if f.stem != "__init__"]

    def reach(m, seen):
        for d in _imports(m):
            if d.startswith("kneedyn.model.") and d not in seen:
                seen.add(d)
                reach(d, seen)
        return seen

    cycles = [m for m in modules if m in reach(m, set())]
    assert not cycles, f"model modules that import themselves through others: {cycles}"
