#!/usr/bin/env python3
"""Reads a GUARD flight record with the `mcap` Python library (an
independent MCAP reader) and checks it as Foxglove would see it.

Every channel must have a schema (JSON Schema) and every message must be
JSON; the record must hold the set-up, the map, the core's calls, commands
and events, the drone's fix and state, and the log. A file cut short (a
killed recorder) is read up to where it breaks, and said so.

Prints one JSON object: topics with their schema and message count, the
first and last log time of all messages (ns), whether the file was cut
short, and the events on /log (their `t_us`), for a test to compare.
Exit 1, with the reason, when a check fails.

  .venv/bin/python scripts/check/check_mcap.py RECORD.mcap [--truncated-ok]
"""
import argparse
import json
import sys

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema

NEEDED = ["/guard/setup", "/map", "/log", "/drone1/calls", "/drone1/commands", "/drone1/events",
          "/drone1/fix", "/drone1/state"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("record")
    ap.add_argument("--truncated-ok", action="store_true")
    ap.add_argument("--images", action="store_true",
                    help="also decode every camera frame with OpenCV (and require one)")
    a = ap.parse_args()
    schemas, channels, counts = {}, {}, {}
    first = last = None
    log_events = []
    decoded = 0
    truncated = False
    reason = None
    with open(a.record, "rb") as f:
        try:
            # The stream reader, record by record, needs no summary: a
            # killed recorder's file reads up to its last whole record.
            for r in StreamReader(f, skip_magic=False).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Message):
                    ch = channels.get(r.channel_id)
                    if ch is None:
                        sys.exit(f"message on unknown channel {r.channel_id}")
                    try:
                        v = json.loads(r.data)
                    except ValueError as e:
                        sys.exit(f"{ch.topic}: message {r.sequence} is not JSON: {e}")
                    counts[ch.topic] = counts.get(ch.topic, 0) + 1
                    first = r.log_time if first is None else min(first, r.log_time)
                    last = r.log_time if last is None else max(last, r.log_time)
                    if ch.topic == "/log":
                        log_events.append(json.loads(v["message"])["t_us"])
                    if a.images and ch.topic.endswith("/camera"):
                        import base64
                        import cv2
                        import numpy as np
                        raw = np.frombuffer(base64.b64decode(v["data"]), np.uint8)
                        img = cv2.imdecode(raw, cv2.IMREAD_COLOR)
                        if img is None or v["format"] not in ("jpeg", "png"):
                            sys.exit(f"{ch.topic}: message {r.sequence} is not a {v['format']} image")
                        decoded += 1
        except Exception as e:  # a cut-off file ends in a broken record
            truncated = True
            reason = f"{type(e).__name__}: {e}"
    if truncated and not a.truncated_ok:
        sys.exit(f"the record is cut short: {reason}")
    if not truncated:
        # A whole file also reads through its summary and index.
        with open(a.record, "rb") as f:
            summary = make_reader(f).get_summary()
            if summary is None or summary.statistics is None:
                sys.exit("a whole record must end with a summary and its statistics")
            if summary.statistics.message_count != sum(counts.values()):
                sys.exit(f"the summary counts {summary.statistics.message_count} messages, "
                         f"the file holds {sum(counts.values())}")
    for cid, ch in channels.items():
        s = schemas.get(ch.schema_id)
        if s is None or s.encoding != "jsonschema" or not s.data:
            sys.exit(f"channel {ch.topic} has no JSON schema")
        json.loads(s.data)
        if ch.message_encoding != "json":
            sys.exit(f"channel {ch.topic} is {ch.message_encoding}, not json")
    if a.images and decoded == 0:
        sys.exit("no camera frame in the record")
    missing = [t for t in NEEDED if t not in counts]
    if missing:
        sys.exit(f"no messages on {missing}")
    topics = {ch.topic: {"schema": schemas[ch.schema_id].name, "messages": counts.get(ch.topic, 0)}
              for ch in channels.values()}
    print(json.dumps({"topics": topics, "first_ns": first, "last_ns": last, "truncated": truncated,
                      "truncated_reason": reason, "log_t_us": log_events, "images_decoded": decoded}))


if __name__ == "__main__":
    main()
