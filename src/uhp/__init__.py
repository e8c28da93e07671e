"""uhp: kinematic and dynamic model of the Universal Haptic Pantograph (ARM mode).

The everyday names are here, loaded on first use (PEP 562), so ``import uhp`` stays quick: it
loads neither Numba nor pandas nor Matplotlib.

* parameters (:mod:`uhp.model.params`): :class:`Params`, :func:`nominal`, :func:`load_params`,
  :func:`dump_params`;
* estimators (:mod:`uhp.estimators.estimate`): :func:`estimate_kinematics`,
  :func:`estimate_contact_force`; per-sample flags :class:`Flag` (:mod:`uhp.model.flags`); the
  causal one-sample estimator for a control loop :class:`OnlineEstimator`
  (:mod:`uhp.estimators.online`; :class:`uhp.export.cestimator.CEstimator` runs the generated C
  library, ``uhp export-c``);
* the digital twin (:mod:`uhp.twin`): :func:`simulate` (the simulator), :func:`simulate_log`
  (a scenario through the sensors into a log), :func:`scenario` (the paper's four
  experiments), :func:`motor_excitation`, :func:`pantograph_excitation`,
  :func:`workspace_excitation` (the identification excitations), :func:`truth_params` (a
  truth robot with the spec's seeded tolerances), :data:`SPEC_SENSORS`;
* :func:`run_validation`: the paper's four experiments on the twin, estimated and scored
  (:func:`uhp.experiments.validation.run_all`; :mod:`uhp.experiments.validation` has the tables,
  :mod:`uhp.experiments.validation_report` the figures).

Modules follow the physics: :mod:`uhp.model.params`, :mod:`uhp.model.drive` (SEA drive, spec §2),
:mod:`uhp.model.pantograph` (four-bar kinematics, spec §3), :mod:`uhp.model.dynamics`,
:mod:`uhp.estimators.estimate`, :mod:`uhp.estimators.online` (and its C library,
:mod:`uhp.export.clib`), :mod:`uhp.identify`, :mod:`uhp.twin`, :mod:`uhp.experiments.validation`,
:mod:`uhp.logs.files` (log files) and :mod:`uhp.cli` (the ``uhp`` command, one module per verb).
See ``docs/model.md`` for conventions and the glossary.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

from . import _moved

_moved.install()  # the module paths of uhp 0.1 still load, with a warning

try:
    __version__ = version("uhp")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

#: Public name -> (module, attribute): what ``uhp.<name>`` loads on first use.
_LAZY: dict[str, tuple[str, str]] = {
    "Params": ("uhp.model.params", "Params"),
    "nominal": ("uhp.model.params", "nominal"),
    "load_params": ("uhp.model.params", "load_params"),
    "dump_params": ("uhp.model.params", "dump_params"),
    "estimate_kinematics": ("uhp.estimators.estimate", "estimate_kinematics"),
    "estimate_contact_force": ("uhp.estimators.estimate", "estimate_contact_force"),
    "Flag": ("uhp.model.flags", "Flag"),
    "OnlineEstimator": ("uhp.estimators.online", "OnlineEstimator"),
    "simulate": ("uhp.twin.simulator", "simulate"),
    "simulate_log": ("uhp.twin.logs", "simulate_log"),
    "scenario": ("uhp.twin.scenarios", "scenario"),
    "motor_excitation": ("uhp.twin.scenarios", "motor_excitation"),
    "pantograph_excitation": ("uhp.twin.scenarios", "pantograph_excitation"),
    "workspace_excitation": ("uhp.twin.scenarios", "workspace_excitation"),
    "truth_params": ("uhp.twin.truth", "truth_params"),
    "SPEC_SENSORS": ("uhp.model.sensors", "SPEC_SENSORS"),
    "run_validation": ("uhp.experiments.validation", "run_all"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> object:
    """Load a public name of :data:`_LAZY` on first use (and keep it); an old module path
    (``uhp.io``) loads its new module with a warning (:mod:`uhp._moved`)."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        old = _moved.moved_attribute(name)
        if old is None:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
        return old
    value = getattr(import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
