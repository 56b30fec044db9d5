import json

import numpy as np
import pytest

import rowpilot
from rowpilot import log, sim
from conftest import run_cli

# A short run: the first row of the tiny-plant field, cut by the time limit.
SHORT = dict(robot="dogmatix", field="tiny", seed=3, max_sim_s=12.0)
TIMING = {"wall_time_s", "rtf", "vision_ms_mean"}


def test_short_simulation_scores_equal_the_cli(tmp_path, cli):
    r = sim.run(**SHORT)
    run_cli(cli, "sim", "--robot", "dogmatix", "--field", "tiny", "--seed", "3", "--max-sim-s", "12",
            "--no-record", "--quiet", "--out", str(tmp_path), check=False)  # exit 1: cut short, not complete
    ref = json.loads((tmp_path / "summary.json").read_text())
    assert set(r.summary) == set(ref)
    for k in ref:
        if k not in TIMING:
            assert r.summary[k] == ref[k], k
    df = r.dataframe()
    assert len(df) > 50 and {"t_s", "x_m", "state_name", "lateral_m"} <= set(df.columns)
    assert np.all(np.diff(df["t_s"]) > 0)


def test_same_seed_same_scores_and_params_change_them():
    a, b = sim.run(**SHORT), sim.run(**SHORT)
    strip = lambda s: {k: v for k, v in s.items() if k not in TIMING}
    assert strip(a.summary) == strip(b.summary)
    c = sim.run(**SHORT, params={"k1": 0.5, "k3": 2.0})
    assert strip(c.summary) != strip(a.summary)


def test_bad_parameters_are_clear_errors():
    with pytest.raises(rowpilot.ConfigError, match="unknown parameter"):
        sim.run(**SHORT, params={"k9": 1.0})
    with pytest.raises(rowpilot.ConfigError):
        sim.run(**SHORT, params={"k2": 2.0})
    with pytest.raises(rowpilot.SimError, match="no_such_field"):
        sim.run(field="no_such_field")


def test_mcap_reading_matches_what_was_written(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    r = sim.run(**SHORT, record=str(path))
    ours, truncated = log.messages(str(path))
    assert truncated is None
    with open(path, "rb") as f:
        theirs = [(c.topic, m.log_time, bytes(m.data)) for _, c, m in make_reader(f).iter_messages()]
    assert [(t, ns, d) for t, _, _, ns, d in ours] == theirs
    frames = log.read(str(path))
    gt = frames["/sim/ground_truth"]
    assert len(gt) > 100 and "lateral_error_m" in gt.columns
    info = log.info(str(path))
    assert info["truncated"] is None and info["messages"] == len(theirs)
    assert r.summary["frames"] == sum(1 for t, *_ in ours if t == "/row/pose")


def test_unreadable_recordings_are_log_errors(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(rowpilot.LogError, match="MCAP"):
        log.messages(str(bad))
    with pytest.raises(rowpilot.LogError):
        log.info(str(tmp_path / "missing.mcap"))


def test_experiment_writes_its_report(tmp_path):
    report = sim.experiment("6.1", str(tmp_path), quick=True)
    text = open(report).read()
    assert "6.1" in text
