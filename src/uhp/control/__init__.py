"""Interaction control on the UHP (docs/spec/CONTROL.md): SEA force control, the interaction laws
and the safety layer, on the virtual sensors (the online estimator), a force sensor, or the truth.

The same objects run in the twin's controller hook (:func:`uhp.twin.simulator.simulate`) and
in a rig's Python loop: nothing here imports the twin.
"""

from importlib import import_module

#: Feedback sources of the controllers (CONTROL.md §1); ``sensor-inclinometer`` is optional.
FEEDBACKS: tuple[str, ...] = ("virtual", "sensor", "truth", "sensor-inclinometer")
#: The comparison's feedbacks (CONTROL.md §1).
HEADLINE_FEEDBACKS: tuple[str, ...] = ("virtual", "sensor", "truth")
#: The exercises of CONTROL.md §5 (:mod:`uhp.experiments.exercises`) and their fault injections.
EXERCISES = ("guidance", "transparency", "admittance", "assist", "coupled_stability", "safety")
FAULTS = ("nan-pot", "stuck-pot", "encoder-jump", "push-60N")

#: Public name -> submodule: loaded on first use (PEP 562), so that the names above (which the
#: command line's parser reads) cost no Numba import.
_LAZY = {
    "LOG_SIGNALS": "controller", "OBSERVER_GAIN": "controller", "ForceLoop": "controller",
    "InteractionController": "controller",
    "Admittance": "laws", "AssistAsNeeded": "laws", "Feedback": "laws", "Impedance": "laws",
    "PathReference": "laws", "Transparency": "laws", "tangential": "laws",
    "Mode": "safety", "SafetyLayer": "safety", "SafetyLimits": "safety",
    "SEAGains": "sea", "drum_setpoints": "sea", "model_vector": "sea",
}  # fmt: skip

__all__ = ["EXERCISES", "FAULTS", "FEEDBACKS", "HEADLINE_FEEDBACKS", *_LAZY]


def __getattr__(name: str) -> object:
    """Load a public name of :data:`_LAZY` from its submodule on first use."""
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
