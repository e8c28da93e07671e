"""Exports of the model: generated C (the online estimator's library) and MJCF for MuJoCo."""
