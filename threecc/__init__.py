"""The 3CC-r muscle fatigue model: exact and numerical integrators, endurance times, Borg CR10.

Loads and compartments are in %MVC (0 to 100), time in seconds.
"""

from threecc._borg import BORG_ANCHORS, borg
from threecc._csv import CSVTable, read_csv
from threecc._endurance import endurance_time, frey_law_avin_endurance, rohmert_endurance
from threecc._fit import FitResult, IdentifiabilityWarning, Recording, fit
from threecc._model import State, rhs
from threecc._params import Params, presets
from threecc._simulate import METHODS, Trajectory, simulate, step
from threecc._version import __version__ as __version__

__all__ = [
    "BORG_ANCHORS",
    "METHODS",
    "CSVTable",
    "FitResult",
    "IdentifiabilityWarning",
    "Params",
    "Recording",
    "State",
    "Trajectory",
    "borg",
    "endurance_time",
    "fit",
    "frey_law_avin_endurance",
    "presets",
    "read_csv",
    "rhs",
    "rohmert_endurance",
    "simulate",
    "step",
]
