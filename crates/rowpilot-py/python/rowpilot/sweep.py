"""Scale-out sweeps: a grid of fields x seeds x parameters run in parallel on Ray, written to Parquet.

A local Ray is started by default (``num_workers`` CPUs); give ``address`` (e.g. ``"ray://head:10001"`` or
``"auto"``) to run the same call on a cluster.
"""
from __future__ import annotations

import itertools
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence

__all__ = ["grid", "sweep"]


def grid(params: Mapping[str, Sequence[Any]]) -> List[Dict[str, Any]]:
    """Every combination of the parameter lists, e.g. ``{"k1": [1, 2], "k3": [3, 5]}`` -> 4 dicts."""
    keys = list(params)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(params[k] for k in keys))]


def _one(robot: str, field: str, seed: int, p: Dict[str, Any], max_sim_s: float, speed: Optional[float]) -> Dict[str, Any]:
    from . import sim

    sim_params = {k: v for k, v in p.items()}
    try:
        r = sim.run(robot=robot, field=field, seed=seed, speed=speed, max_sim_s=max_sim_s, params=sim_params)
        row = r.scores()
        row["error"] = None
    except Exception as e:  # a bad parameter combination is a row of the table, not a lost sweep
        row = {"error": f"{type(e).__name__}: {e}"}
    row.update({"robot": robot, "field": field, "seed": seed})
    row.update({f"param_{k}": (list(v) if isinstance(v, (list, tuple)) else v) for k, v in p.items()})
    return row


def sweep(
    params: Mapping[str, Sequence[Any]],
    fields: Iterable[str] = ("carrot",),
    seeds: Iterable[int] = (1,),
    robot: str = "dogmatix",
    max_sim_s: float = 1800.0,
    speed: Optional[float] = None,
    out: Optional[str] = None,
    address: Optional[str] = None,
    num_workers: int = 2,
) -> "pandas.DataFrame":  # noqa: F821
    """Run every (field, seed, parameter combination) as a Ray task and return one row per run (the scores of
    ``summary.json`` plus ``param_*`` columns); writes the table to ``out`` (Parquet) when given."""
    import pandas as pd
    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=int(num_workers), include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        task = ray.remote(num_cpus=1)(_one)
        jobs = [
            task.remote(robot, f, int(s), p, float(max_sim_s), speed)
            for f in fields for s in seeds for p in grid(params)
        ]
        rows = ray.get(jobs)
    finally:
        if started:
            ray.shutdown()
    df = pd.DataFrame.from_records(rows)
    if out is not None:
        df.to_parquet(out, index=False)
    return df
