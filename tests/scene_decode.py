#!/usr/bin/env python3
"""Independent decoder of bodyload's Foxglove channels (used by tests/scene_foxglove.rs).

Reads an MCAP file with the PyPI `mcap` reader, and decodes every message of the channels whose
schema is foxglove.SceneUpdate or foxglove.FrameTransforms with message classes built by the
Python `protobuf` runtime from the committed descriptor sets in schemas/foxglove/ (Foxglove's
published schemas) -- not from the schema bytes in the file, and not with the Rust encoder's
code. A message that does not parse, or that carries fields unknown to the schema, is an error.

Usage: scene_decode.py FILE.mcap SCHEMA_DIR [MAX_MESSAGES_PER_TOPIC]
Prints JSON: {topic: {schema_name, schema_encoding, message_encoding, schema_is_published,
count, messages: [first MAX messages as dicts, proto field names]}}.
"""
import json
import sys

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict
from mcap.reader import make_reader


def classes(schema_dir):
    out = {}
    for name in ("SceneUpdate", "FrameTransforms"):
        data = open(f"{schema_dir}/{name}.bin", "rb").read()
        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        desc = pool.FindMessageTypeByName(f"foxglove.{name}")
        out[f"foxglove.{name}"] = (message_factory.GetMessageClass(desc), data)
    return out


def unknown(msg):
    """True if msg or any sub-message carries fields the schema does not know."""
    from google.protobuf.unknown_fields import UnknownFieldSet

    if len(UnknownFieldSet(msg)) > 0:
        return True
    for field, value in msg.ListFields():
        if field.message_type is None:
            continue
        # protobuf ≥ 6 has `is_repeated`; older versions only `label`.
        repeated = getattr(field, "is_repeated", None)
        if repeated is None:
            repeated = field.label == field.LABEL_REPEATED
        values = value if repeated else [value]
        if any(unknown(v) for v in values):
            return True
    return False


def main():
    path, schema_dir = sys.argv[1], sys.argv[2]
    limit = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    known = classes(schema_dir)
    result = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema is None or schema.name not in known:
                continue
            cls, published = known[schema.name]
            t = result.setdefault(
                channel.topic,
                {
                    "schema_name": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "schema_is_published": schema.data == published,
                    "count": 0,
                    "log_times": [],
                    "messages": [],
                },
            )
            msg = cls.FromString(message.data)
            if unknown(msg):
                sys.exit(f"{channel.topic} at {message.log_time}: fields unknown to {schema.name}")
            t["count"] += 1
            if len(t["messages"]) < limit:
                t["log_times"].append(message.log_time)
                t["messages"].append(
                    MessageToDict(
                        msg,
                        preserving_proto_field_name=True,
                        always_print_fields_with_no_presence=True,
                    )
                )
    json.dump(result, sys.stdout)


if __name__ == "__main__":
    main()
