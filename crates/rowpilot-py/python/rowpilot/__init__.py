"""rowpilot for Python notebooks: the same Rust code as the robot, for analysis (never in the control loop).

Modules: :mod:`rowpilot.vision` (row detection on numpy images, histograms), :mod:`rowpilot.sim` (whole-field
runs, experiments), :mod:`rowpilot.log` (MCAP recordings into pandas), :mod:`rowpilot.control` and
:mod:`rowpilot.estimation` (the row controller and Kalman filter for offline experiments) and
:mod:`rowpilot.sweep` (grids of runs on Ray, written to Parquet). Every error is a :class:`RowpilotError`.
"""
from ._rowpilot import (
    ConfigError,
    ImageError,
    LogError,
    RowpilotError,
    SimError,
    __version__,
)
from . import control, estimation, log, sim, sweep, vision

__all__ = [
    "ConfigError",
    "ImageError",
    "LogError",
    "RowpilotError",
    "SimError",
    "__version__",
    "control",
    "estimation",
    "log",
    "sim",
    "sweep",
    "vision",
]
