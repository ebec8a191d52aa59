"""Decode Foxglove messages in tests the way a client does: from the schema, not the SDK's types.

A protobuf schema is a FileDescriptorSet (raw from ``Schema.data``, base64 in an ``advertise``);
the message class is built from it and the bytes parsed into a protobuf message (JSON into a
dict).
"""

from __future__ import annotations

import base64
import json
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def proto_class(schema_name: str, descriptor_set: bytes) -> Any:
    fds = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # add each file after the files it imports
        done = {f.name for f in fds.file if f not in pending}
        ready = [f for f in pending if set(f.dependency) <= done]
        if not ready:
            msg = f'unresolvable imports in the schema of {schema_name}'
            raise ValueError(msg)
        for f in ready:
            pool.Add(f)
            pending.remove(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def decode_payload(encoding: str, schema_name: str, schema: str | bytes, payload: bytes) -> Any:
    """A message payload: ``json`` as a dict, ``protobuf`` as a message of its schema (base64
    text as an ``advertise`` carries it, or raw bytes)."""
    if encoding == 'json':
        return json.loads(payload)
    if encoding != 'protobuf':
        msg = f'unexpected encoding {encoding!r}'
        raise ValueError(msg)
    data = base64.b64decode(schema) if isinstance(schema, str) else schema
    return proto_class(schema_name, data).FromString(payload)


def decode(message: Any) -> Any:
    """A foxglove-sdk message object as a client decodes it from its bytes."""
    schema = type(message).get_schema()
    return decode_payload(schema.encoding, schema.name, bytes(schema.data), message.encode())
