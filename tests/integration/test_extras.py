"""The core needs only the numerical stack; a command that needs an extra says which one."""

from __future__ import annotations

import subprocess
import sys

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


def test_a_command_that_needs_an_extra_names_it(tmp_path):
    code = ("from kneedyn.cli import main\nimport sys\n"
            f"sys.argv = ['kneedyn', 'run', '--t-end', '0.01', '--plot', r'{tmp_path / 'p.png'}']\nmain()\n")
    r = _run(code)
    assert r.returncode == 2, r.stderr
    assert "kneedyn[plot]" in r.stderr + r.stdout and "Traceback" not in r.stderr


def test_export_opensim_without_opensim_names_its_extra(tmp_path):
    code = ("from kneedyn.cli import main\nimport sys\n"
            f"sys.argv = ['kneedyn', 'export-opensim', '--out', r'{tmp_path / 'k.osim'}']\nmain()\n")
    r = _run(code)
    assert r.returncode == 2, r.stderr
    assert "kneedyn[opensim]" in r.stderr + r.stdout and "Traceback" not in r.stderr
    assert not (tmp_path / "k.osim").exists()
