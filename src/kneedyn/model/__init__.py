"""The knee model: plain data (frozen dataclasses) plus the compiled kinematics they evaluate."""

from .knee import KneeModel, StartContact, Tibia
from .ligaments import Ligament, LigamentLaw
from .assembly import Elements
from .loads import BodyLoad, BodyLoadKind, ExpSinePulse, Load, RectangularPulse, TabulatedLoad, ZeroLoad
from .profiles import PolynomialProfile

__all__ = [
    "BodyLoad",
    "BodyLoadKind",
    "Elements",
    "ExpSinePulse",
    "KneeModel",
    "Ligament",
    "LigamentLaw",
    "Load",
    "PolynomialProfile",
    "RectangularPulse",
    "StartContact",
    "TabulatedLoad",
    "Tibia",
    "ZeroLoad",
]
