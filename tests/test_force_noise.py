"""The offline inverse-dynamics force estimate under the spec §6 sensor noise.

``scripts/force_noise.py`` measures every estimator on the spec §7 "pantograph" motion with
the spec's sensor models; this is its regression check on a short seeded log: an estimator
(or a default differentiator) that gets noisier fails.
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from conftest import NOMINAL

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "force_noise.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("force_noise", _SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up while it executes
    spec.loader.exec_module(mod)
    return mod


def test_offline_inverse_dynamics_error_with_the_spec_noise():
    """Mean and max of ``|F_Cn_est - F_Cn,t|`` over a 3 s log, seed 0.

    Measured over seeds 0-11 (3 s each): the mean error is 0.294-0.316 N with all the spec's
    noise, of which ≈ 0.21 N is the potentiometer bow's bias, and 0.214-0.230 N without the
    bow; the max 0.1 s or more from the ends is 0.81-0.91 N.  The bounds leave ≈ 25 % on the
    means and ≈ 30 % on the max.  A differentiator window of 31 instead of 41 samples already
    gives 0.47-0.50 N (all noise) and fails.
    """
    fn = _load_script()
    seed = 0
    sc = fn.scenario(NOMINAL, 3.0, np.random.default_rng(np.random.SeedSequence([seed, 0])))
    est = fn.Estimator("offline", "inverse-dynamics")  # library defaults
    kin = fn.kinematics(NOMINAL, fn.read_sensors(sc.log, fn.Sensors(), seed))
    m = fn.force_error(NOMINAL, sc, kin, est)
    assert m.rows == sc.t.size  # the offline estimate flags nothing on this log
    assert m.mean <= 0.40 and m.max_steady <= 1.2
    no_bow = fn.kinematics(NOMINAL, fn.read_sensors(sc.log, replace(fn.Sensors(), bow=False), seed))
    assert fn.force_error(NOMINAL, sc, no_bow, est).mean <= 0.28
