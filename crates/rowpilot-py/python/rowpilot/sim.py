"""Whole-field simulated runs (``rowpilot sim``) and the thesis's experiments (``rowpilot experiment``)."""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional

import numpy as np

from . import _rowpilot

__all__ = ["Run", "run", "experiment", "STATES"]

#: State numbers of the trajectory (thesis Fig. 7.10).
STATES = {1: "start", 2: "follow_row", 3: "turn", 4: "detect_new_row", 5: "done", 6: "abort"}


@dataclass
class Run:
    """The result of :func:`run`: the summary (the keys of ``summary.json``) and the 10 Hz trajectory."""

    summary: Dict[str, Any]
    trajectory: Dict[str, np.ndarray]

    def dataframe(self) -> "pandas.DataFrame":  # noqa: F821
        """The trajectory as a DataFrame (t_s, x_m, y_m, yaw_rad, state, state_name, lateral_m)."""
        import pandas as pd

        df = pd.DataFrame(self.trajectory)
        df["state_name"] = df["state"].map(STATES)
        return df

    def scores(self) -> Dict[str, Any]:
        """The scalar scores of the summary (no lists, no timing)."""
        skip = {"transitions", "row_entries"}
        return {k: v for k, v in self.summary.items() if k not in skip}


def run(
    robot: str = "dogmatix",
    field: str = "carrot",
    seed: int = 1,
    speed: Optional[float] = None,
    max_sim_s: float = 1800.0,
    rows_unknown: bool = False,
    record: Optional[str] = None,
    params: Optional[Mapping[str, Any]] = None,
) -> Run:
    """Run the whole system on a simulated field in lock-step, exactly as ``rowpilot sim`` does for the same
    arguments (deterministic: the same seed gives the same scores). ``params`` overrides ``k1``, ``k2``,
    ``k3`` (row controller), ``speed_mps``, ``q_diag``, ``r_diag`` (filter) and ``gate``; ``record`` writes
    an MCAP file. The GIL is released during the run, so threads can run several at once."""
    summary, traj = _rowpilot.run_sim(
        robot, field, int(seed), speed, float(max_sim_s), bool(rows_unknown),
        None if record is None else str(record), None if params is None else dict(params),
    )
    return Run(json.loads(summary), traj)


def experiment(name: str, out: str, quick: bool = True) -> str:
    """Run a thesis experiment (6.1, 6.2, 6.3, 6.4, 6.5, fig8 or all) into ``out``; returns the report path."""
    import os

    _rowpilot.run_experiment(str(name), str(out), bool(quick))
    if name == "all":
        return os.path.join(str(out), "README.md")
    return os.path.join(str(out), str(name).replace(".", "_"), "report.md")
