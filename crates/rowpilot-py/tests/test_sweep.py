import pandas as pd

from rowpilot import sweep


def test_grid_is_the_cartesian_product():
    g = sweep.grid({"k1": [1.0, 2.0], "k3": [3.0, 5.0, 7.0]})
    assert len(g) == 6 and {"k1": 2.0, "k3": 7.0} in g


def test_small_ray_sweep_writes_its_table(tmp_path):
    out = tmp_path / "sweep.parquet"
    df = sweep.sweep({"k1": [1.0, 2.0], "k2": [0.26, 5.0]}, fields=["tiny"], seeds=[3], max_sim_s=6.0,
                     out=str(out), num_workers=2)
    back = pd.read_parquet(out)
    assert len(back) == 4 == len(df)
    ok = back[back["error"].isna()]
    bad = back[back["error"].notna()]
    # k2 = 5 is not a sine: those two runs are rows with an error, not a lost sweep.
    assert len(ok) == 2 and len(bad) == 2 and bad["error"].str.contains("ConfigError").all()
    assert set(ok["param_k1"]) == {1.0, 2.0}
    assert (ok["sim_time_s"] > 5.0).all()
