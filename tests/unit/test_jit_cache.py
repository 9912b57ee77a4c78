"""The Numba cache guard: an edit to any source file clears the package's compiled cache."""

from kneedyn import _jit


def test_cache_is_cleared_when_a_source_changes(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    (pkg / "model" / "__pycache__").mkdir(parents=True)
    src = pkg / "model" / "ligaments.py"
    src.write_text("K = 1\n")
    cached = pkg / "model" / "__pycache__" / "ligaments.law_force-1.py311.nbi"
    monkeypatch.setattr(_jit, "_PKG", pkg)
    _jit._guard_cache()  # first stamp
    cached.write_bytes(b"compiled")
    _jit._guard_cache()  # nothing changed: the cache stays
    assert cached.exists()
    src.write_text("K = 2\n")  # an edit in any file
    _jit._guard_cache()
    assert not cached.exists()
    assert (pkg / "__pycache__" / "kneedyn-numba.stamp").read_text() == _jit._source_hash()
