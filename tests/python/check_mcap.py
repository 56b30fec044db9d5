"""Independent check of rowpilot's MCAP recordings with the official Python `mcap` reader.

Usage: python3 tests/python/check_mcap.py DIR
DIR holds the recordings that `cargo test -p rowpilot --test record` leaves with ROWPILOT_TEST_ARTIFACTS=DIR:
- interrupted.mcap (+ interrupted.expected.json): a complete file. Every channel is iterated, every JSON message
  decoded and checked against its channel's JSON Schema's property list, protobuf channels must carry a
  FileDescriptorSet schema, and the message counts must equal what the Rust test published.
- killed.mcap: a recorder killed with SIGKILL. The reader must yield messages (up to the last complete chunk)
  before it hits the truncation.
Prints 'N passed, N failed' and exits non-zero on any failure.
"""

import json
import sys
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.exceptions import McapError


def check_complete(path: Path, expected: dict) -> list:
    errors = []
    counts = Counter()
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            errors.append(f"{path.name}: no summary section")
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            if channel.message_encoding == "json":
                if schema is None or schema.encoding != "jsonschema":
                    errors.append(f"{channel.topic}: json channel without a jsonschema schema")
                    continue
                props = set(json.loads(schema.data)["properties"])
                value = json.loads(message.data)
                if set(value) != props:
                    errors.append(f"{channel.topic}: fields {sorted(value)} != schema {sorted(props)}")
                if value.get("stamp_ns") != message.log_time:
                    errors.append(f"{channel.topic}: log_time {message.log_time} != stamp_ns {value.get('stamp_ns')}")
            elif channel.message_encoding == "protobuf":
                if schema is None or schema.encoding != "protobuf" or not schema.name.startswith("foxglove."):
                    errors.append(f"{channel.topic}: protobuf channel without a foxglove schema")
            else:
                errors.append(f"{channel.topic}: unexpected encoding {channel.message_encoding}")
    for topic, n in expected.items():
        if counts[topic] != n:
            errors.append(f"{topic}: read {counts[topic]} messages, expected {n}")
    return errors


def check_truncated(path: Path) -> list:
    # A killed file has no footer or summary: read its records as a stream from the start, as a player would,
    # decoding the messages of every complete chunk until the open chunk of the moment of the kill.
    n = 0
    channels = {}
    try:
        with path.open("rb") as f:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    if channels[record.channel_id].message_encoding == "json":
                        json.loads(record.data)
                    n += 1
    except (McapError, EOFError, ValueError):  # the truncation itself
        pass
    return [] if n > 0 else [f"{path.name}: no message readable before the truncation"]


def main() -> int:
    d = Path(sys.argv[1])
    results = []
    expected = json.loads((d / "interrupted.expected.json").read_text())
    results.append(("complete recording", check_complete(d / "interrupted.mcap", expected)))
    results.append(("killed recording", check_truncated(d / "killed.mcap")))
    passed = failed = 0
    for name, errors in results:
        if errors:
            failed += 1
            print(f"FAIL {name}:")
            for e in errors:
                print(f"  {e}")
        else:
            passed += 1
            print(f"ok   {name}")
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
