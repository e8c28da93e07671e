"""Interaction control on the UHP (CONTROL.md): SEA force control, the interaction laws and the
safety layer, on the virtual sensors (the online estimator), a force sensor, or the truth.

The same objects run in the twin's controller hook (:func:`uhp.twin.simulator.simulate`) and
in a rig's Python loop: nothing here imports the twin.
"""

from .controller import FEEDBACKS, LOG_SIGNALS, ForceLoop, InteractionController
from .laws import (
    Admittance,
    AssistAsNeeded,
    Feedback,
    Impedance,
    PathReference,
    Transparency,
    tangential,
)
from .safety import Mode, SafetyLayer, SafetyLimits
from .sea import SEAGains, drum_setpoints, model_vector

__all__ = [
    "FEEDBACKS",
    "LOG_SIGNALS",
    "Admittance",
    "AssistAsNeeded",
    "Feedback",
    "ForceLoop",
    "Impedance",
    "InteractionController",
    "Mode",
    "PathReference",
    "SEAGains",
    "SafetyLayer",
    "SafetyLimits",
    "Transparency",
    "drum_setpoints",
    "model_vector",
    "tangential",
]
