#!/usr/bin/env python3
"""Check MCAP files with the official MCAP Python library (PyPI package `mcap`).

Usage: python3 tests/official_reader.py FILE [FILE ...]

For each file: a full linear read with CRC validation (chunks, data section, summary), then an
indexed read (header, summary, every message in log-time order, every metadata record) whose
message counts must agree with the summary's statistics; every JSON channel's messages must
parse as strict JSON (no NaN/Infinity) and every jsonschema schema must be valid JSON. Any
exception or Python warning is a failure: exit status 1, with the reason on stderr.
Exit status 2: the `mcap` package is missing (install it with `pip install mcap`).
"""
import json
import sys
import warnings

try:
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
except ImportError as e:  # pragma: no cover
    print(f"official_reader.py: the Python package `mcap` is missing ({e}); "
          "install it with `pip install mcap`", file=sys.stderr)
    sys.exit(2)


def strict_json(data: bytes, where: str):
    def no_constants(tok):
        raise ValueError(f"{where}: non-standard JSON constant {tok}")
    return json.loads(data, parse_constant=no_constants)


def check(path: str) -> None:
    # 1. Linear read of every record, validating chunk and data-section CRCs.
    with open(path, "rb") as f:
        n_records = sum(1 for _ in StreamReader(f, validate_crcs=True).records)
    if n_records == 0:
        raise ValueError("no records")
    # 2. Indexed read.
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise ValueError("no summary section")
        if summary.statistics is None:
            raise ValueError("no statistics record")
        counts = {}
        last_time = None
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            counts[channel.id] = counts.get(channel.id, 0) + 1
            if last_time is not None and message.log_time < last_time:
                raise ValueError("messages not in log-time order")
            last_time = message.log_time
            if channel.message_encoding == "json":
                strict_json(message.data, f"{channel.topic} at log time {message.log_time}")
        for sid, schema in summary.schemas.items():
            if schema.encoding == "jsonschema":
                strict_json(schema.data, f"schema {schema.name}")
        expected = dict(summary.statistics.channel_message_counts)
        if counts != {k: v for k, v in expected.items() if v}:
            raise ValueError(f"message counts {counts} differ from statistics {expected}")
        if sum(counts.values()) != summary.statistics.message_count:
            raise ValueError("total message count differs from statistics")
        n_meta = sum(1 for _ in reader.iter_metadata())
        if n_meta != summary.statistics.metadata_count:
            raise ValueError(f"{n_meta} metadata records, statistics say "
                             f"{summary.statistics.metadata_count}")
    print(f"{path}: ok ({header.library}; {sum(counts.values())} messages on "
          f"{len(summary.channels)} channels, {n_meta} metadata records)")


def main(argv) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    status = 0
    for path in argv[1:]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                check(path)
            except Exception as e:  # any problem is a failure
                print(f"{path}: FAILED: {type(e).__name__}: {e}", file=sys.stderr)
                status = 1
        for w in caught:
            print(f"{path}: FAILED: warning: {w.category.__name__}: {w.message}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv))
