"""uhp: kinematic and dynamic model of the Universal Haptic Pantograph (ARM mode).

The everyday names are here, loaded on first use (PEP 562), so ``import uhp`` stays quick: it
loads neither Numba nor pandas nor Matplotlib.

* parameters (:mod:`uhp.params`): :class:`Params`, :func:`nominal`, :func:`load_params`,
  :func:`dump_params`;
* estimators (:mod:`uhp.estimate`): :func:`estimate_kinematics`,
  :func:`estimate_contact_force`; per-sample flags :class:`Flag` (:mod:`uhp.flags`); the
  causal one-sample estimator for a control loop :class:`OnlineEstimator` (:mod:`uhp.online`;
  :class:`uhp.online.CEstimator` runs the generated C library, ``uhp export-c``);
* the digital twin (:mod:`uhp.twin`): :func:`simulate` (the simulator), :func:`simulate_log`
  (a scenario through the sensors into a log), :func:`scenario` (the paper's four
  experiments), :func:`motor_excitation`, :func:`pantograph_excitation`,
  :func:`workspace_excitation` (the identification excitations), :func:`truth_params` (a
  truth robot with the spec's seeded tolerances), :data:`SPEC_SENSORS`;
* :func:`run_validation`: the paper's four experiments on the twin, estimated and scored
  (:func:`uhp.validation.run_all`; :mod:`uhp.validation` has the tables, :mod:`uhp.report`
  the figures).

Modules follow the physics: :mod:`uhp.params`, :mod:`uhp.drive` (SEA drive, spec §2),
:mod:`uhp.pantograph` (four-bar kinematics, spec §3), :mod:`uhp.dynamics`,
:mod:`uhp.estimate`, :mod:`uhp.online` (and its C library, :mod:`uhp.clib`),
:mod:`uhp.identify`, :mod:`uhp.twin`, :mod:`uhp.validation`, :mod:`uhp.io` (log files) and
:mod:`uhp.cli` (the ``uhp`` command, one module per verb).  See ``docs/model.md`` for
conventions and the glossary.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("uhp")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

#: Public name -> (module, attribute): what ``uhp.<name>`` loads on first use.
_LAZY: dict[str, tuple[str, str]] = {
    "Params": ("uhp.params", "Params"),
    "nominal": ("uhp.params", "nominal"),
    "load_params": ("uhp.params", "load_params"),
    "dump_params": ("uhp.params", "dump_params"),
    "estimate_kinematics": ("uhp.estimate", "estimate_kinematics"),
    "estimate_contact_force": ("uhp.estimate", "estimate_contact_force"),
    "Flag": ("uhp.flags", "Flag"),
    "OnlineEstimator": ("uhp.online", "OnlineEstimator"),
    "simulate": ("uhp.twin.simulator", "simulate"),
    "simulate_log": ("uhp.twin.logs", "simulate_log"),
    "scenario": ("uhp.twin.scenarios", "scenario"),
    "motor_excitation": ("uhp.twin.scenarios", "motor_excitation"),
    "pantograph_excitation": ("uhp.twin.scenarios", "pantograph_excitation"),
    "workspace_excitation": ("uhp.twin.scenarios", "workspace_excitation"),
    "truth_params": ("uhp.twin.truth", "truth_params"),
    "SPEC_SENSORS": ("uhp.twin.sensors", "SPEC_SENSORS"),
    "run_validation": ("uhp.validation", "run_all"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> object:
    """Load a public name of :data:`_LAZY` on first use (and keep it)."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
