"""kneedyn: the two-dimensional dynamic knee model of Moeinzadeh, Engin & Akkas (1983).

>>> import kneedyn
>>> model = kneedyn.load_preset("moeinzadeh1983")
>>> result = kneedyn.simulate(model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.3)
"""
import sys
import types

from ._version import __version__ as __version__
from .errors import InputError as InputError
from .errors import KneedynError as KneedynError

# The names below are imported on first use (PEP 562): ``import kneedyn`` (and so the
# ``kneedyn`` command, whose ``--help`` needs none of them) loads neither NumPy nor Numba.
_LAZY = {
    "BodyLoad": ".model",
    "BodyLoadKind": ".model",
    "ExpSinePulse": ".model",
    "KneeModel": ".model",
    "Ligament": ".model",
    "LigamentLaw": ".model",
    "PolynomialProfile": ".model",
    "RectangularPulse": ".model",
    "StartContact": ".model",
    "TabulatedLoad": ".model",
    "Tibia": ".model",
    "ZeroLoad": ".model",
    "available_presets": ".presets",
    "load_model": ".presets",
    "load_preset": ".presets",
    "simulate": ".simulate",
    "NewtonSettings": ".solve.newmark",
    "Result": ".solve.result",
    "SimulationFailed": ".solve.result",
    "read_result": ".solve.result",
    "Status": ".solve.status",
}

__all__ = ["__version__", "InputError", "KneedynError", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'kneedyn' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)


class _Package(types.ModuleType):
    """``kneedyn.simulate`` is the function, though ``kneedyn/simulate.py`` is also a module:
    importing a submodule sets it as an attribute of its package, which would hide the lazily
    imported function of the same name (the module stays reachable through ``sys.modules``)."""

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and name in _LAZY and _LAZY[name] == f".{name}":
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
