"""The model layer: parameters, sensors, tolerances, the SEA drive, the Pantograph, dynamics.

Read by every code path.  :func:`model` builds the immutable :class:`Model` of a parameter set
(:mod:`uhp.model.constants`).
"""

from .constants import CABLE_AXIS, Model, body_centres, model

__all__ = ["CABLE_AXIS", "Model", "body_centres", "model"]
