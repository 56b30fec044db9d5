import math

import numpy as np
import pytest

import rowpilot
from rowpilot.control import RowController
from rowpilot.estimation import RowFilter


def test_row_controller_reaches_the_row_at_the_thesis_approach_angle():
    c = RowController()
    assert math.degrees(c.approach_angle) == pytest.approx(15.07, abs=0.05)
    tr = c.simulate((0.0, 0.0, 0.0), (0.0, 1.5, 0.0), u=0.3, seconds=60.0)
    assert tr.shape[1] == 5
    assert abs(tr[-1, 3]) < 0.02  # within 2 cm of the row at the end
    assert math.degrees(np.abs(tr[:, 4]).max()) < 16.0


def test_filter_smooths_noisy_rows():
    f = RowFilter()
    rng = np.random.default_rng(1)
    for k in range(200):
        x = 0.01 * k
        z = (x, 0.05 + rng.normal(0, 0.02), rng.normal(0, 0.02))
        f.step(z, (x, 0.0))
    est = f.estimate
    assert est is not None and abs(est[1] - 0.05) < 0.01
    assert f.step((float("nan"), 0.0, 0.0), (0.0, 0.0))["outcome"] == "invalid"


def test_bad_gains_are_config_errors():
    with pytest.raises(rowpilot.ConfigError):
        RowController(k1=-1.0)
    with pytest.raises(rowpilot.ConfigError):
        RowController().simulate((0, 0, 0), (0, 1, 0), dt=0.0)
