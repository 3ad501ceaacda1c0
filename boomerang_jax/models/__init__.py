"""Flight models: `TimeAccurate` (BET-6DOF) and `SpinAveraged` (gyroscope under
revolution-averaged loads), both `AbstractFlightModel` (see `models.base` for how to
add one)."""

from ..validation import DesignError
from .base import AbstractFlightModel as AbstractFlightModel
from .base import Attitude as Attitude
from .base import FlightParameters as FlightParameters
from .base import SolverDefaults as SolverDefaults
from .spin_averaged import GyroState as GyroState
from .spin_averaged import SpinAveraged as SpinAveraged
from .time_accurate import RigidBodyState as RigidBodyState
from .time_accurate import TimeAccurate as TimeAccurate

#: The models by name (the CLI's ``--model`` and `as_model`'s strings).
MODELS: dict[str, type[AbstractFlightModel]] = {m.name: m for m in (TimeAccurate, SpinAveraged)}


def as_model(model: "AbstractFlightModel | str") -> AbstractFlightModel:
    """A model given as itself or by name (``"time-accurate"``, ``"averaged"``)."""
    if isinstance(model, AbstractFlightModel):
        return model
    if isinstance(model, str) and model in MODELS:
        return MODELS[model]()
    raise DesignError(f"model = {model!r}; allowed: {', '.join(MODELS)} or a flight model")
