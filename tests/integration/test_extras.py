"""The core needs only the numerical stack; a command that needs an extra says which one."""

from __future__ import annotations

import subprocess
import sys

import pytest

BLOCK = """
import sys
for name in ("matplotlib", "SALib", "dask", "distributed", "opensim"):
    sys.modules[name] = None  # import fails as if not installed
"""


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCK + code], capture_output=True, text=True, timeout=600)


def test_the_core_runs_without_the_extras():
    r = _run("import kneedyn\n"
             "res = kneedyn.simulate(kneedyn.load_preset('moeinzadeh1983'), force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.01)\n"
             "print(res.status.name, len(res.table))\n")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["END_TIME", "101"]


@pytest.mark.parametrize("argv,extra", [
    (["run", "--t-end", "0.01", "--plot", "{tmp}/p.png"], "plot"),
    (["export-opensim", "--out", "{tmp}/k.osim"], "opensim"),
])
def test_a_command_that_needs_an_extra_names_it(tmp_path, argv, extra):
    argv = [a.format(tmp=tmp_path) for a in argv]
    r = _run(f"from kneedyn.cli import main\nimport sys\nsys.argv = {['kneedyn', *argv]!r}\nmain()\n")
    assert r.returncode == 2, r.stderr
    assert f"kneedyn[{extra}]" in r.stderr + r.stdout and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())  # nothing written
