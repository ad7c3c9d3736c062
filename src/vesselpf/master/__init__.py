"""The project's co-simulation master on fmpy: SSD reading, connection graph, stepping and recording.

Scheme (docs/master.md): at each communication point the outputs are propagated in dependency order (no artificial
one-step delay), then every FMU steps with its inputs held (zero-order hold); the macro step is fixed or
error-controlled (:class:`StepControl`, :mod:`vesselpf.master.stepping`).
"""

from .errors import SimulationError, SystemStructureError
from .recording import Result
from .simulation import Simulation, run
from .stepping import StepControl

__all__ = ["Result", "Simulation", "SimulationError", "StepControl", "SystemStructureError", "run"]
