"""MCAP recordings (``run.mcap``) into Python: raw messages, JSON messages as pandas DataFrames."""
from __future__ import annotations

import json
from typing import Dict, List, Optional, Tuple

from . import _rowpilot

__all__ = ["info", "messages", "read", "Message"]

Message = Tuple[str, str, str, int, bytes]


def info(path: str) -> dict:
    """Channels, counts, duration and truncation (``rowpilot log info``)."""
    return _rowpilot.mcap_info(str(path))


def messages(path: str, topic: Optional[str] = None) -> Tuple[List[Message], Optional[str]]:
    """Every message as (topic, schema, encoding, log_time_ns, data) and why reading stopped early (None when
    the file is complete; a killed recording reads up to its last complete chunk)."""
    return _rowpilot.read_mcap(str(path), topic)


def read(path: str, topics: Optional[List[str]] = None) -> Dict[str, "pandas.DataFrame"]:  # noqa: F821
    """The JSON channels of a recording as one DataFrame per topic (a ``log_time_s`` column plus the message's
    fields). Protobuf channels (images, transforms, annotations) are skipped: read them with :func:`messages`."""
    import pandas as pd

    msgs, _ = messages(path)
    rows: Dict[str, list] = {}
    for topic, _schema, encoding, t_ns, data in msgs:
        if encoding != "json" or (topics is not None and topic not in topics):
            continue
        d = json.loads(data)
        d["log_time_s"] = t_ns * 1e-9
        rows.setdefault(topic, []).append(d)
    return {t: pd.DataFrame.from_records(r) for t, r in rows.items()}
