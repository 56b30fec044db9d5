"""Crop-row detection on numpy images (the detector of ``rowpilot detect``) and reference histograms."""
from __future__ import annotations

import os
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from . import _rowpilot
from ._rowpilot import Histogram

__all__ = ["detect", "Histogram", "to_toml"]


def to_toml(config: Mapping[str, Any]) -> str:
    """Flat ``{key: value}`` (numbers, bools, strings) as TOML text for the detector configuration."""
    lines = []
    for k, v in config.items():
        if isinstance(v, bool):
            lines.append(f"{k} = {'true' if v else 'false'}")
        elif isinstance(v, (int, float)):
            lines.append(f"{k} = {float(v)!r}" if isinstance(v, float) else f"{k} = {v}")
        elif isinstance(v, str):
            lines.append(f'{k} = "{v}"')
        else:
            raise _rowpilot.ConfigError(f"{k}: only numbers, bools and strings are supported")
    return "\n".join(lines) + "\n"


def detect(
    image: np.ndarray,
    method: str = "ours",
    config: Optional[Union[str, Mapping[str, Any]]] = None,
    rownet: Optional[Sequence[Union[str, "os.PathLike[str]"]]] = None,
) -> dict:
    """Detect the crop rows of an (H, W, 3) uint8 RGB image.

    Returns ``{"rows": [[x1, y1, x2, y2], ...], "center": [x1, y1, x2, y2] | None, "quality", "vanishing_point",
    "evidence", "comb", "cover", "structure", "time_ms"}`` in the image's pixels, the same as ``rowpilot detect``
    writes (``evidence``: what the detection used, e.g. ``"exg"`` or ``"learned"``; ``comb``: its periodicity score
    and centre-row tooth share, the inputs of ``exg_trust``; both ``None`` for the thesis's methods;
    ``structure``: [grey, ExG] of the image's structure test, ``min_structure``, below which pure noise is no
    rows). ``method`` is ``"ours"``
    (vanishing-point model), ``"1"`` or ``"2"`` (the thesis's methods); ``config`` is TOML text or a flat dict
    of the detector's keys; ``rownet`` names weight files of the learned evidence to run instead of the
    embedded nets (``train_rownet.py`` writes them; more than one: their logits averaged), as ``rowpilot detect
    --rownet``. The GIL is released while the detector runs.
    """
    if isinstance(config, Mapping):
        config = to_toml(config)
    files = None if rownet is None else [os.fspath(f) for f in rownet]
    return _rowpilot.detect(image, str(method), config, files)
