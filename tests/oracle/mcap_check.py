"""Reads a tauflow recording with the reference Python MCAP reader and checks every channel
against its schema, independently of the Rust code that wrote it.

    python mcap_check.py RUN.mcap [--sample N]

- CRCs validated (`make_reader(validate_crcs=True)`), messages in log-time order;
- every channel has a schema; `jsonschema` schemas parse and every JSON message validates
  against its channel's schema (the first N of each channel, all with N = 0); `protobuf`
  schemas are FileDescriptorSets that name their message type, and every message parses
  with it; `tauflow.camera_frame` messages have the TFCF header and width × height pixels;
- prints one JSON object: {"messages": {topic: count}, "schemas": {topic: [encoding,
  schema name, schema encoding]}, "attachments": [...], "metadata": {...}, "errors": [...]}.
"""

import json
import struct
import sys

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader


def protobuf_class(schema):
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def main():
    path = sys.argv[1]
    sample = int(sys.argv[sys.argv.index("--sample") + 1]) if "--sample" in sys.argv else 0
    counts, schemas, errors = {}, {}, []
    validators, classes = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            if schema is None:
                errors.append(f"{channel.topic}: no schema")
                continue
            schemas[channel.topic] = [channel.message_encoding, schema.name, schema.encoding]
            try:
                if schema.encoding == "jsonschema":
                    document = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(document)
                    validators[channel.id] = jsonschema.Draft202012Validator(document)
                elif schema.encoding == "protobuf":
                    classes[channel.id] = protobuf_class(schema)
                elif schema.encoding != "tauflow.camera_frame":
                    errors.append(f"{channel.topic}: unknown schema encoding {schema.encoding}")
            except Exception as e:  # noqa: BLE001 - reported, not raised
                errors.append(f"{channel.topic}: schema {schema.name} does not parse: {e}")
        last_time = 0
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            n = counts.get(channel.topic, 0)
            counts[channel.topic] = n + 1
            if message.log_time < last_time:
                errors.append(f"{channel.topic}: log time goes back")
            last_time = message.log_time
            if sample and n >= sample:
                continue
            try:
                if channel.id in validators:
                    validators[channel.id].validate(json.loads(message.data))
                elif channel.id in classes:
                    classes[channel.id].FromString(message.data)
                elif channel.message_encoding == "tauflow.camera_frame":
                    magic, _v, _c, _r, _s, _t, w, h = struct.unpack_from("<4sBBHIQHH", message.data)
                    if magic != b"TFCF" or len(message.data) != 40 + w * h:
                        raise ValueError("not a TFCF frame")
            except Exception as e:  # noqa: BLE001
                errors.append(f"{channel.topic} #{n}: {str(e)[:200]}")
                if len(errors) > 50:
                    break
        attachments = [a.name for a in reader.iter_attachments()]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    print(json.dumps({
        "messages": counts,
        "schemas": schemas,
        "attachments": attachments,
        "metadata": metadata,
        "errors": errors,
    }))


if __name__ == "__main__":
    main()
