"""jaxwalk: differentiable passive dynamic walkers in JAX."""

from . import presets as presets
from ._gait import Gait as Gait, find_gait as find_gait
from ._hybrid import Integrator as Integrator, StepRecord as StepRecord
from ._mechanics import (
    accelerations as accelerations,
    energy as energy,
    impact as impact,
    mass_matrix as mass_matrix,
)
from ._models._abstract import AbstractWalker as AbstractWalker
from ._models._compass import CompassWalker as CompassWalker
from ._models._kneed import KneedWalker as KneedWalker
from ._models._simplest import SimplestWalker as SimplestWalker
from ._results import RESULTS as RESULTS

__version__ = "0.1.0"
from ._sensitivity import (
    OUTPUTS as OUTPUTS,
    Sensitivity as Sensitivity,
    sensitivity as sensitivity,
)
from ._simulate import Simulation as Simulation, simulate as simulate
