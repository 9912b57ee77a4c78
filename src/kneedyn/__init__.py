"""kneedyn: the two-dimensional dynamic knee model of Moeinzadeh, Engin & Akkas (1983).

>>> import kneedyn
>>> model = kneedyn.load_preset("moeinzadeh1983")
>>> result = kneedyn.simulate(model, force=kneedyn.RectangularPulse(60.0, 0.05), t_end=0.3)
"""

from ._version import __version__ as __version__
from .errors import InputError as InputError
from .errors import KneedynError as KneedynError
from .model import BodyLoad as BodyLoad
from .model import BodyLoadKind as BodyLoadKind
from .model import ExpSinePulse as ExpSinePulse
from .model import KneeModel as KneeModel
from .model import Ligament as Ligament
from .model import LigamentLaw as LigamentLaw
from .model import PolynomialProfile as PolynomialProfile
from .model import RectangularPulse as RectangularPulse
from .model import StartContact as StartContact
from .model import TabulatedLoad as TabulatedLoad
from .model import Tibia as Tibia
from .model import ZeroLoad as ZeroLoad
from .presets import available_presets as available_presets
from .presets import load_model as load_model
from .presets import load_preset as load_preset
from .simulate import simulate as simulate
from .solve.newmark import NewtonSettings as NewtonSettings
from .solve.result import Result as Result
from .solve.result import SimulationFailed as SimulationFailed
from .solve.result import read_result as read_result
from .solve.status import Status as Status
