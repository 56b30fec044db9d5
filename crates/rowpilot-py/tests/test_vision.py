import json
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from PIL import Image

import rowpilot
from rowpilot import vision
from conftest import run_cli, synthetic_field


def test_detects_the_centre_row_of_a_synthetic_field():
    img = synthetic_field()
    d = vision.detect(img)
    assert d["center"] is not None
    x1, y1, x2, y2 = d["center"]
    # The centre row meets the bottom row near the middle of the image.
    xb = x1 + (img.shape[0] - 1 - y1) * (x2 - x1) / (y2 - y1)
    assert abs(xb - img.shape[1] / 2) < 12
    assert len(d["rows"]) >= 3


@pytest.mark.parametrize("method", ["ours", "1", "2"])
def test_numpy_detection_equals_the_cli(tmp_path, cli, method):
    img = synthetic_field(seed=3)
    Image.fromarray(img).save(tmp_path / "f.png")
    run_cli(cli, "detect", str(tmp_path / "f.png"), "--out", str(tmp_path / "out"), "--method", method)
    ref = json.loads((tmp_path / "out" / "f.json").read_text())
    got = vision.detect(img, method=method)
    assert got["rows"] == ref["rows"]
    assert got["center"] == ref["center"]
    assert got["evidence"] == ref["evidence"] and got["comb"] == ref["comb"]
    # Its plants are as bright as its soil: the structure is in ExG (grey 0.00-0.09).
    assert got["structure"] == ref["structure"] and got["structure"][1] > 0.4
    assert (got["evidence"] is None) == (method != "ours")


def test_config_dict_and_toml_text_agree():
    img = synthetic_field(seed=5)
    a = vision.detect(img, config={"top_skip": 0.2, "refine_center": False})
    b = vision.detect(img, config="top_skip = 0.2\nrefine_center = false\n")
    assert a["rows"] == b["rows"] and a["center"] == b["center"]


def test_rownet_weight_files_run_instead_of_the_embedded_nets(tmp_path):
    src = os.path.join(os.path.dirname(__file__), "../../rowpilot-vision/src")
    shipped = [os.path.join(src, "rownet_context.bin")]
    student = [os.path.join(src, "rownet_student.bin")]
    files = [os.path.join(src, "rownet.bin"), os.path.join(src, "rownet_seed1.bin")]
    img = synthetic_field(seed=3)
    cfg = {"evidence": "learned"}
    a = vision.detect(img, config=cfg)
    b = vision.detect(img, config=cfg, rownet=shipped)
    assert a["evidence"] == b["evidence"] == "learned"
    assert a["rows"] == b["rows"] and a["center"] == b["center"]
    # The nets shipped before run: session 26's student alone, sessions 19-25's pair averaged.
    assert vision.detect(img, config=cfg, rownet=student)["evidence"] == "learned"
    assert vision.detect(img, config=cfg, rownet=files)["evidence"] == "learned"
    short = tmp_path / "short.bin"
    short.write_bytes(open(files[0], "rb").read()[:100])
    with pytest.raises(rowpilot.ConfigError, match="short.bin"):
        vision.detect(img, config=cfg, rownet=[short])
    with pytest.raises(rowpilot.ConfigError, match="--method ours"):
        vision.detect(img, method="1", rownet=files[:1])


def test_bad_inputs_raise_rowpilot_errors():
    img = synthetic_field()
    with pytest.raises(rowpilot.ImageError, match="C-contiguous"):
        vision.detect(img[:, ::2])
    with pytest.raises(rowpilot.ImageError, match="uint8"):
        vision.detect(img.astype(np.float32))
    with pytest.raises(rowpilot.ImageError):
        vision.detect(img[..., :2].copy())
    with pytest.raises(rowpilot.ConfigError, match="no_such_key"):
        vision.detect(img, config="no_such_key = 1\n")
    with pytest.raises(rowpilot.ConfigError):
        vision.detect(img, method="3")
    assert issubclass(rowpilot.ImageError, rowpilot.RowpilotError)


@settings(max_examples=40, deadline=None)
@given(h=st.integers(1, 64), w=st.integers(1, 64), v=st.integers(0, 255), seed=st.integers(0, 1000))
def test_any_image_gives_rows_or_none_never_a_crash(h, w, v, seed):
    rng = np.random.default_rng(seed)
    img = np.clip(rng.normal(v, 40, size=(h, w, 3)), 0, 255).astype(np.uint8)
    d = vision.detect(img)
    assert isinstance(d["rows"], list)
    assert d["center"] is None or len(d["center"]) == 4


@pytest.mark.parametrize("method", ["ours", "1", "2"])
def test_static_gives_no_rows(method):
    img = np.random.default_rng(4).integers(0, 256, size=(240, 320, 3)).astype(np.uint8)
    d = vision.detect(img, method=method)
    assert d["rows"] == [] and d["center"] is None
    assert abs(d["structure"][0]) < 0.1
    off = vision.detect(img, method=method, config={"min_structure": 0})
    assert off["structure"] is None


def test_histogram_round_trip_and_backprojection():
    img = synthetic_field()
    mask = ((img[..., 1] > 150) & (img[..., 0] < 80)).astype(np.uint8) * 255
    hist = vision.Histogram.from_mask(img, mask, 30, 32)
    again = vision.Histogram.from_text(hist.to_text())
    assert again.bins == (30, 32)
    assert again.to_text() == hist.to_text()
    bp = hist.backproject(img)
    assert bp.shape == img.shape[:2] and bp.dtype == np.uint8
    assert bp[mask > 0].mean() > 200 and bp[mask == 0].mean() < 30
