"""Writing and reading rosbag2 bags with ``rosbags``: MCAP (default) or sqlite3, metadata v9.

No rclpy here: messages arrive and leave as CDR bytes. The writer bounds what a hard kill can
lose: every finished MCAP chunk is flushed to the file at once, and ``flush()`` closes the pending
chunk early (sqlite3: commits), which the recorder calls on a timer, so at most the last unflushed
chunk is lost and ``agv_bag.repair`` can rebuild the index and metadata.

rosbags 0.11 (pinned) labels its bags ``ros_distro: rosbags`` (metadata.yaml, and the sqlite3
``schema`` and ``metadata`` tables) and leaves the type hash out of the MCAP channels; rosbag2 on
Jazzy writes ``jazzy`` and a ``topic_type_hash`` beside each channel's ``offered_qos_profiles``,
so ``_JazzyWriter`` writes them as rosbag2 does.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from agv_bag.errors import BagError, UnknownTypeError

if TYPE_CHECKING:
    from rosbags.rosbag2.writer import StorageWriter

__all__ = [
    'STORAGES',
    'BagInfo',
    'BagWriter',
    'Record',
    'TopicInfo',
    'bag_info',
    'make_qos',
    'normalise_type',
    'qualified',
    'read_bag',
    'type_definition',
]

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
ROS_DISTRO = 'jazzy'
_TYPESTORE: Typestore | None = None


def _distro(metadata: str) -> str:
    return metadata.replace('ros_distro: rosbags', f'ros_distro: {ROS_DISTRO}')


class _JazzyDistro:
    """Closes a rosbags storage writer with rosbag2's distro in its metadata (rosbags writes
    ``rosbags``)."""

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _distro(metadata))  # type: ignore[misc]


class _JazzyMcap(_JazzyDistro, McapWriter):
    """rosbags' MCAP writer with rosbag2's channel metadata and distro."""

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        from io import BytesIO

        metadata = BytesIO()
        for key, value in (
            ('offered_qos_profiles', offered_qos_profiles),
            ('topic_type_hash', connection.digest),
        ):
            write_string(metadata, key)
            write_string(metadata, value)
        self.channels.append(
            Channel(
                connection.id,
                connection.msgtype,
                connection.topic,
                connection.ext.serialization_format,  # type: ignore[union-attr]
                metadata.getvalue(),
            )
        )
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)


class _JazzySqlite3(_JazzyDistro, Sqlite3Writer):
    """rosbags' sqlite3 writer with rosbag2's distro in its ``schema`` table and the metadata
    row (rosbags writes ``rosbags`` in both)."""

    SQLITE_SCHEMA = Sqlite3Writer.SQLITE_SCHEMA.replace("'rosbags'", f"'{ROS_DISTRO}'")


class _JazzyWriter(Writer):
    STORAGE_PLUGINS: Mapping[StoragePlugin, type[StorageWriter]] = {
        **Writer.STORAGE_PLUGINS,
        StoragePlugin.MCAP: _JazzyMcap,
        StoragePlugin.SQLITE3: _JazzySqlite3,
    }

    def close(self) -> None:
        super().close()
        self.metapath.write_text(_distro(self.metapath.read_text('utf8')), 'utf8')


class Record(NamedTuple):
    """One stored message: receive time [ns], topic, type name and its CDR bytes."""

    t_ns: int
    topic: str
    msgtype: str
    data: bytes


# Records rather than NamedTuples: a field named ``count`` would shadow ``tuple.count``.
@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    qos: list[Qos]


@dataclass(frozen=True)
class BagInfo:
    start_ns: int
    end_ns: int
    count: int
    topics: list[TopicInfo]
    custom: dict[str, str]  # metadata.yaml's custom_data


def qualified(topic: str) -> str:
    """``cmd_vel`` and ``/cmd_vel`` name the same topic (bags store the second, as rosbag2 does;
    a bag from an older recorder has the first)."""
    return '/' + topic.lstrip('/')


def normalise_type(name: str) -> str:
    """``sensor_msgs/Image`` or ``sensor_msgs/msg/Image`` -> ``sensor_msgs/msg/Image``."""
    parts = [p for p in name.strip().split('/') if p]
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(p.isidentifier() for p in parts):
        msg = f'message type {name!r} is not of the form pkg/msg/Name'
        raise UnknownTypeError(msg)
    return '/'.join(parts)


def _typestore() -> Typestore:
    global _TYPESTORE  # one parse of the Jazzy definitions per process
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def type_definition(msgtype: str) -> tuple[str, str]:
    """The ros2msg definition text and RIHS01 hash that MCAP viewers need to decode ``msgtype``."""
    store = _typestore()
    msgtype = normalise_type(msgtype)
    if msgtype not in store.fielddefs:
        msg = f'message type {msgtype!r} is not in the ROS 2 Jazzy type store'
        raise UnknownTypeError(msg)
    msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
    return msgdef, store.hash_rihs01(msgtype)


def make_qos(
    *,
    reliable: bool = True,
    transient_local: bool = False,
    depth: int = 10,
    keep_all: bool = False,
) -> Qos:
    """A rosbags QoS record from the few fields that differ between our topics."""
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


class BagWriter:
    """One rosbag2 bag being written; topics are added as they are first seen.

    ``close()`` writes the MCAP summary and ``metadata.yaml`` (version 9); it is idempotent, so
    a node's ``destroy_node`` and a signal path can both call it.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap') -> None:
        if storage not in STORAGES:
            msg = f'storage {storage!r}: expected one of {sorted(STORAGES)}'
            raise BagError(msg)
        self.path = Path(path)
        self.storage = storage
        try:
            self._writer = _JazzyWriter(self.path, version=9, storage_plugin=STORAGES[storage])
            self._writer.open()
        except WriterError as err:
            raise BagError(str(err)) from None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.bytes_written = 0
        self._chunks_flushed = 0
        self.closed = False

    @property
    def topics(self) -> list[str]:
        return list(self._connections)

    def set_custom_data(self, key: str, value: str) -> None:
        """A ``custom_data`` entry of metadata.yaml (what the run was: see ``agv_bag.runinfo``)."""
        self._writer.set_custom_data(key, value)

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` (once); an unknown type raises ``UnknownTypeError``."""
        if topic in self._connections:
            return
        msgtype = normalise_type(msgtype)
        msgdef, rihs01 = type_definition(msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=list(qos)
        )
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        if self.closed:
            msg = f'{self.path}: write to {topic!r} after close'
            raise BagError(msg)
        conn = self._connections.get(topic)
        if conn is None:
            msg = f'{self.path}: topic {topic!r} was not added'
            raise BagError(msg)
        self._writer.write(conn, int(t_ns), data)
        self.counts[topic] += 1
        self.bytes_written += len(data)
        self._flush_finished_chunks()

    def _mcap(self) -> Any:
        storage = self._writer.storage
        return storage if self.storage == 'mcap' and storage is not None else None

    def _flush_finished_chunks(self) -> None:
        mcap = self._mcap()
        if mcap is not None and len(mcap.chunks) != self._chunks_flushed:
            mcap.bio.flush()
            self._chunks_flushed = len(mcap.chunks)

    def flush(self) -> None:
        """Make everything written so far survive a hard kill (closes the pending MCAP chunk)."""
        if self.closed:
            return
        mcap = self._mcap()
        if mcap is not None:
            if mcap.chunk.bio.tell():
                mcap.close_chunk()  # rosbags' own chunk writer, called early
            self._flush_finished_chunks()
            mcap.bio.flush()
        elif isinstance(self._writer.storage, Sqlite3Writer):
            self._writer.storage.conn.commit()  # rosbags commits only at close otherwise

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except (WriterError, OSError) as err:
            msg = f'{self.path}: closing the bag failed: {err}'
            raise BagError(msg) from None


def _open(path: str | Path) -> Reader:
    try:
        reader = Reader(Path(path))
        reader.open()
    except (ReaderError, FileNotFoundError, OSError) as err:
        msg = f'cannot open bag {path}: {err}'
        raise BagError(msg) from None
    return reader


def bag_info(path: str | Path) -> BagInfo:
    reader = _open(path)
    try:
        by_topic: dict[str, TopicInfo] = {}
        for c in reader.connections:
            qos = list(getattr(c.ext, 'offered_qos_profiles', []))
            old = by_topic.get(c.topic)
            count = c.msgcount + (old.count if old else 0)
            by_topic[c.topic] = TopicInfo(c.topic, c.msgtype, count, qos)
        end = reader.end_time if reader.message_count else 0
        custom = {str(k): str(v) for k, v in (reader.storage.metadata.custom or {}).items()}
        topics = list(by_topic.values())
        return BagInfo(reader.start_time, end, reader.message_count, topics, custom)
    finally:
        reader.close()


def read_bag(
    path: str | Path, topics: Iterable[str] = (), start_ns: int | None = None
) -> Iterator[Record]:
    """The bag's records in time order, optionally only ``topics`` and from ``start_ns`` on.

    A storage that breaks mid-file raises ``BagError`` after yielding what came before it.
    """
    wanted = {qualified(t) for t in topics}
    reader = _open(path)
    try:
        conns = [c for c in reader.connections if not wanted or qualified(c.topic) in wanted]
        if not conns:
            return
        try:
            for conn, t_ns, data in reader.messages(connections=conns, start=start_ns):
                yield Record(t_ns, conn.topic, conn.msgtype, bytes(data))
        except (ReaderError, ValueError, EOFError) as err:
            msg = f'{path}: storage damaged after the records read so far: {err}'
            raise BagError(msg) from None
    finally:
        reader.close()
