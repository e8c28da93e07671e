"""uhp: kinematic and dynamic model of the Universal Haptic Pantograph (ARM mode).

Modules follow the physics: :mod:`uhp.params` (the immutable parameter set), :mod:`uhp.drive`
(SEA drive, spec §2), :mod:`uhp.pantograph` (four-bar kinematics, spec §3),
:mod:`uhp.estimate` (sensor-to-estimate chain), :mod:`uhp.io` (log files) and :mod:`uhp.cli`
(the ``uhp`` command).  See ``docs/model.md`` for conventions and the glossary.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("uhp")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
