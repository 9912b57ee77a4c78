"""Optional dependencies: plotting (``kneedyn[plot]``), studies on Dask with SALib designs
(``kneedyn[studies]``), OpenSim (``kneedyn[opensim]``); ``kneedyn[all]`` has them all. The core
(models, solvers, result files, verification) needs only the numerical stack."""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import KneedynError

#: module -> the extra that installs it
EXTRA_OF = {"matplotlib": "plot", "SALib": "studies", "dask": "studies", "distributed": "studies", "opensim": "opensim"}


class MissingExtra(KneedynError):
    """An optional dependency is not installed."""


def require(module: str) -> ModuleType:
    """Import ``module`` (e.g. ``"matplotlib.pyplot"``) or say in one sentence which extra installs it."""
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError:
        extra = EXTRA_OF.get(top, "all")
        raise MissingExtra(f"this needs {top}, which is not installed: pip install 'kneedyn[{extra}]' "
                           f"(or 'kneedyn[all]').") from None
