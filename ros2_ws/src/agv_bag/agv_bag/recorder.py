"""What the recorder records: its parameters, the default topic table and the type resolution.

Types come from the parameters, then from the graph (``get_topic_names_and_types``), then from
this table (the topics of docs/architecture.md), so the usual topics are subscribed at once.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos

from agv_bag.bagfile import STORAGES, BagWriter, normalise_type
from agv_bag.errors import BagError
from agv_common.config import param
from agv_description.cart import default_description

__all__ = [
    'DEFAULT_TOPICS',
    'KNOWN_TYPES',
    'QueuedWriter',
    'RecorderConfig',
    'bag_path',
    'is_sensor_topic',
    'resolve_types',
]

SONAR_NAMES = tuple(m.name for m in default_description().sonars)  # the cart's URDF
KNOWN_TYPES = {
    'camera/image_raw': 'sensor_msgs/msg/Image',
    'line/pose': 'geometry_msgs/msg/PoseStamped',
    'line/points': 'geometry_msgs/msg/PolygonStamped',
    'odom': 'nav_msgs/msg/Odometry',
    'sim/ground_truth': 'nav_msgs/msg/Odometry',
    '/clock': 'rosgraph_msgs/msg/Clock',
    'joint_states': 'sensor_msgs/msg/JointState',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    **{f'sonar/{n}': 'sensor_msgs/msg/Range' for n in SONAR_NAMES},
}
DEFAULT_TOPICS = [
    'camera/image_raw',
    'line/pose',
    'line/points',
    *[f'sonar/{n}' for n in SONAR_NAMES],
    'cmd_vel',
    'odom',
    'joint_states',
    'sim/ground_truth',
    '/clock',
]


@dataclass(frozen=True)
class RecorderConfig:
    output: str = param('', "bag directory to create ('' = out/bags/run_<UTC time>)")
    storage: str = param('mcap', "storage plugin: 'mcap' or 'sqlite3'")
    topics: list[str] = param(list(DEFAULT_TOPICS), 'topics to record')
    types: list[str] = param([''], "types parallel to 'topics' ('' = known table, else discovered)")
    sensor_topics: list[str] = param(
        ['camera/', 'sonar/'], 'topic prefixes subscribed with sensor-data QoS (best effort)'
    )
    flush_period_s: float = param(
        1.0,
        'close and flush the pending chunk this often: what a hard kill can lose [s]',
        0.05,
        3600.0,
    )
    discovery_period_s: float = param(
        0.5, 'retry period for topics of unknown type [s]', 0.05, 60.0
    )
    history_depth: int = param(
        1000, 'subscription history: what a slow executor turn can leave waiting', 1, 100_000
    )
    sensor_history_depth: int = param(
        1000, 'the same for the sensor (best effort) topics', 1, 100_000
    )
    queue_size: int = param(
        2000,
        'messages waiting for the writer thread; beyond it messages are dropped and counted',
        1,
        1_000_000,
    )
    custom_data: list[str] = param(
        [''], "'key=value' entries for metadata.yaml custom_data (what the run was)"
    )
    diagnostics_period_s: float = param(1.0, 'diagnostics period [s]', 0.1, 60.0)

    def custom(self) -> dict[str, str]:
        out = {}
        for item in self.custom_data:
            if not item:
                continue
            key, sep, value = item.partition('=')
            if not sep or not key:
                msg = f"parameter 'custom_data': {item!r} is not 'key=value'"
                raise BagError(msg)
            out[key] = value
        return out

    def check(self) -> None:
        if self.storage not in STORAGES:
            msg = f"parameter 'storage': one of {sorted(STORAGES)}, got {self.storage!r}"
            raise BagError(msg)
        if not [t for t in self.topics if t]:
            msg = "parameter 'topics': nothing to record"
            raise BagError(msg)
        given = [t for t in self.types if t]
        if given and len(self.types) != len(self.topics):
            msg = f"parameter 'types' has {len(self.types)} entries for {len(self.topics)} topics"
            raise BagError(msg)
        for t in given:
            normalise_type(t)
        self.custom()


def is_sensor_topic(cfg: RecorderConfig, topic: str) -> bool:
    name = topic.lstrip('/')
    return any(p and name.startswith(p.lstrip('/')) for p in cfg.sensor_topics)


def _key(topic: str) -> str:
    return topic if topic == '/clock' or topic == '/diagnostics' else topic.lstrip('/')


def resolve_types(
    cfg: RecorderConfig, discovered: Iterable[tuple[str, list[str]]] = ()
) -> dict[str, str | None]:
    """Topic -> type for every configured topic; ``None`` where it is not known yet.

    ``discovered`` is ``get_topic_names_and_types()`` (fully qualified names); a topic seen with
    several types takes the first, as ``ros2 bag record`` does.
    """
    graph = {name.lstrip('/'): types[0] for name, types in discovered if types}
    out: dict[str, str | None] = {}
    for i, topic in enumerate(t for t in cfg.topics if t):
        given = cfg.types[i] if i < len(cfg.types) and cfg.types[i] else ''
        msgtype = given or graph.get(topic.lstrip('/')) or KNOWN_TYPES.get(_key(topic))
        out[topic] = normalise_type(msgtype) if msgtype else None
    return out


def bag_path(cfg: RecorderConfig, root: Path, now_s: float | None = None) -> Path:
    """The directory the bag goes to; the default name carries the UTC start time."""
    if cfg.output:
        return Path(cfg.output)
    stamp = time.strftime('%Y%m%d_%H%M%S', time.gmtime(time.time() if now_s is None else now_s))
    return root / 'out' / 'bags' / f'run_{stamp}'


class QueuedWriter:
    """A BagWriter fed through a bounded queue by its own thread, so a subscription callback only
    enqueues and the executor never waits on the disk. A full queue drops the message and counts
    it per topic (``dropped``); topics and the close are never dropped, a flush is skipped when the
    queue is full (the writer is busy writing then).

    The thread opens the bag itself (``open_writer``; sqlite3 connections belong to the thread
    that made them) and a failure to open raises ``BagError`` here, as a direct open would.
    """

    def __init__(self, open_writer: Callable[[], BagWriter], maxsize: int) -> None:
        self._q: queue.Queue[tuple[Any, ...]] = queue.Queue(maxsize)
        self.dropped: Counter[str] = Counter()
        self.errors: list[str] = []
        self.high_water = 0  # the most messages that waited at once
        self.writer: BagWriter | None = None
        self._opened = threading.Event()
        self._open_error = ''
        self._thread = threading.Thread(
            target=self._run, args=(open_writer,), name='bag-writer', daemon=True
        )
        self._thread.start()
        self._opened.wait()
        if self.writer is None:
            raise BagError(self._open_error)

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts) if self.writer is not None else {}

    @property
    def bytes_written(self) -> int:
        return self.writer.bytes_written if self.writer is not None else 0

    @property
    def closed(self) -> bool:
        return not self._thread.is_alive()

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos]) -> None:
        self._q.put(('add', topic, msgtype, list(qos)))

    def put(self, topic: str, t_ns: int, data: bytes) -> bool:
        try:
            self._q.put_nowait(('msg', topic, t_ns, data))
        except queue.Full:
            self.dropped[topic] += 1
            return False
        self.high_water = max(self.high_water, self._q.qsize())
        return True

    def flush(self) -> None:
        """Ask the writer for a flush; a full queue is being written already, so none is due."""
        with contextlib.suppress(queue.Full):
            self._q.put_nowait(('flush',))

    def close(self) -> None:
        """Write what is queued, then the bag's index and metadata; safe to call twice."""
        if self._thread.is_alive():
            self._q.put(('close',))
            self._thread.join()

    def _run(self, open_writer: Callable[[], BagWriter]) -> None:
        try:
            writer = open_writer()
        except (BagError, OSError) as err:
            self._open_error = str(err)
            self._opened.set()
            return
        self.writer = writer
        self._opened.set()
        while True:
            item = self._q.get()
            kind = item[0]
            try:
                if kind == 'close':
                    writer.close()
                    return
                if kind == 'msg':
                    writer.write(item[1], item[2], item[3])
                elif kind == 'add':
                    writer.add_topic(item[1], item[2], item[3])
                else:
                    writer.flush()
            except Exception as err:  # the thread must outlive any one failure
                if kind == 'msg':
                    self.dropped[item[1]] += 1
                if len(self.errors) < 100:
                    self.errors.append(f'{kind}: {err}')
                if kind == 'close':
                    return
