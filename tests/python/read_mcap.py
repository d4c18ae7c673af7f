#!/usr/bin/env python3
"""Cross-check a REACH recording (run.mcap) with the official `mcap` Python reader.

Usage: read_mcap.py FILE [--topic TOPIC ...] [--metadata NAME ...]

Checks that the file reads back with `mcap.reader.make_reader`, that every expected topic
(default: all seven REACH topics) has a channel with message encoding `json` and a `jsonschema`
schema that parses as JSON, that every message parses as JSON with log_time == publish_time,
that the body topic uses the `foxglove.SceneUpdate` schema, and that each expected metadata
record (default: none) is present. Prints a per-topic message count and exits 1 on the first
failure.

Requires: pip install mcap   (which brings zstandard and lz4 for compressed chunks)
"""

import argparse
import json
import sys

from mcap.reader import make_reader

DEFAULT_TOPICS = [
    "/reach/health",
    "/reach/nis",
    "/reach/measurements",
    "/reach/alarms",
    "/assrsim/state",
    "/assrsim/body",
    "/reach/frame",
]


def fail(message):
    print(f"read_mcap.py: {message}", file=sys.stderr)
    sys.exit(1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file")
    parser.add_argument("--topic", action="append", help="expected topic (repeatable)")
    parser.add_argument("--metadata", action="append", default=[], help="expected metadata record name")
    args = parser.parse_args()
    topics = args.topic or DEFAULT_TOPICS

    counts = {}
    with open(args.file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            fail(f"{args.file}: no summary section")
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            if schema is None:
                fail(f"{args.file}: channel {channel.topic} has no schema")
            if channel.message_encoding != "json":
                fail(f"{args.file}: {channel.topic}: message encoding {channel.message_encoding!r}")
            if schema.encoding != "jsonschema":
                fail(f"{args.file}: {channel.topic}: schema encoding {schema.encoding!r}")
            try:
                json.loads(schema.data)
            except ValueError as e:
                fail(f"{args.file}: {channel.topic}: schema is not JSON: {e}")
            if channel.topic == "/assrsim/body" and schema.name != "foxglove.SceneUpdate":
                fail(f"{args.file}: /assrsim/body schema is {schema.name!r}")
            counts.setdefault(channel.topic, 0)

        for schema, channel, message in reader.iter_messages():
            try:
                json.loads(message.data)
            except ValueError as e:
                fail(f"{args.file}: {channel.topic} message {message.sequence}: not JSON: {e}")
            if message.log_time != message.publish_time:
                fail(f"{args.file}: {channel.topic}: log_time != publish_time")
            counts[channel.topic] = counts.get(channel.topic, 0) + 1

        names = [m.name for m in reader.iter_metadata()]

    for topic in topics:
        if topic not in counts:
            fail(f"{args.file}: no channel for topic {topic}")
        if counts[topic] == 0:
            fail(f"{args.file}: no messages on topic {topic}")
    for name in args.metadata:
        if name not in names:
            fail(f"{args.file}: no metadata record {name!r} (have {names})")

    for topic in sorted(counts):
        print(f"{topic}\t{counts[topic]}")
    print(f"metadata\t{','.join(names)}")


if __name__ == "__main__":
    main()
