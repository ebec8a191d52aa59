"""The player's timing: which records are due at a given steady time, loops, offsets, remaps.

Time is passed in (steady nanoseconds), never read, so the schedule is tested without ROS. Bag
time ``b`` plays at steady time ``origin + (b - first - offset) / rate``; with ``loop`` the next
pass starts one poll period after the last record of the previous one. ``/clock`` never goes
back: each pass's clock runs on from where the last one ended (``clock_ns``), so sim-time nodes
see one monotonic time however often the bag loops.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from agv_bag.bagfile import Record, qualified, read_bag
from agv_bag.errors import BagError
from agv_common.config import param

__all__ = ['Playback', 'PlayerConfig', 'parse_remaps']


@dataclass(frozen=True)
class PlayerConfig:
    bag: str = param('', 'bag directory (or .mcap/.db3 file) to play')
    rate: float = param(1.0, 'playback speed factor [1]', 0.01, 100.0)
    loop: bool = param(False, 'start again at the end')
    topics: list[str] = param([''], "topics to play ('' = all)")
    remap: list[str] = param([''], "'from:=to' topic renames applied at publishing")
    start_offset_s: float = param(0.0, 'skip this much of the bag from its start [s]', 0.0, 1e7)
    publish_clock: bool = param(True, 'publish /clock with the bag time (for use_sim_time)')
    clock_period_s: float = param(0.01, '/clock period in bag time [s]', 0.001, 1.0)
    poll_period_s: float = param(
        0.002, 'steady timer period that publishes due records [s]', 0.0002, 0.1
    )
    start_delay_s: float = param(
        0.5, 'steady wait before the first record, for discovery [s]', 0.0, 60.0
    )
    wait_for_subscribers: bool = param(
        False, 'hold the start until every played topic has a subscriber (then start_delay_s)'
    )
    wait_topics: list[str] = param(
        [''], "the bag topics whose subscribers are waited for ('' = every played topic)"
    )
    wait_timeout_s: float = param(
        30.0,
        'start anyway after waiting this long for subscribers, naming the topics without [s]',
        0.0,
        3600.0,
    )
    exit_when_done: bool = param(False, 'shut the node down after the last record')
    diagnostics_period_s: float = param(1.0, 'diagnostics period [s]', 0.1, 60.0)


def parse_remaps(items: list[str]) -> dict[str, str]:
    """``['a:=b']`` -> ``{'a': 'b'}``; an entry without ``:=`` raises ``BagError``."""
    out: dict[str, str] = {}
    for item in items:
        if not item:
            continue
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            msg = f"remap {item!r}: expected 'from:=to'"
            raise BagError(msg)
        out[qualified(src)] = dst
    return out


class Playback:
    """Feeds records at their recorded spacing, scaled by ``rate``.

    ``source`` is called once per pass and yields the records in time order (``read_bag`` by
    default). Errors from a damaged storage end the pass; they are kept in ``storage_errors``.
    """

    def __init__(
        self,
        cfg: PlayerConfig,
        first_ns: int,
        source: Callable[[int], Iterator[Record]] | None = None,
    ) -> None:
        self.cfg = cfg
        self.topics = [t for t in cfg.topics if t]
        self.remaps = parse_remaps(cfg.remap)
        self.start_ns = first_ns + round(cfg.start_offset_s * 1e9)
        self._source = source or (lambda s: read_bag(cfg.bag, self.topics, s))
        self._iter: Iterator[Record] | None = None
        self._next: Record | None = None
        self.origin_ns: int | None = None  # steady time at which bag time start_ns plays
        self.passes = 0
        self.last_bag_ns = self.start_ns
        self.storage_errors: list[str] = []
        self.finished = False
        self.loop_offset_ns = 0  # added to bag time on /clock: the passes before this one

    def start(self, now_ns: int) -> None:
        self.origin_ns = now_ns
        self._begin_pass()

    def _begin_pass(self) -> None:
        self._iter = self._source(self.start_ns)
        self.passes += 1
        self._advance()

    def _advance(self) -> None:
        self._next = None
        if self._iter is None:
            return
        try:
            self._next = next(self._iter)
        except StopIteration:
            self._next = None
        except BagError as err:
            self.storage_errors.append(str(err))
            self._next = None

    def steady_for(self, bag_ns: int) -> int:
        """The steady time [ns] at which bag time ``bag_ns`` plays in the current pass."""
        origin = self.origin_ns if self.origin_ns is not None else 0
        return origin + round((bag_ns - self.start_ns) / self.cfg.rate)

    def bag_time(self, now_ns: int) -> int:
        """The bag time [ns] that steady time ``now_ns`` corresponds to in this pass (never
        before its start: between passes it waits at the start)."""
        origin = self.origin_ns if self.origin_ns is not None else now_ns
        return self.start_ns + max(0, round((now_ns - origin) * self.cfg.rate))

    def clock_ns(self, bag_ns: int) -> int:
        """What ``/clock`` says at bag time ``bag_ns`` of this pass: monotonic over loops."""
        return bag_ns + self.loop_offset_ns

    def topic_out(self, topic: str) -> str:
        return self.remaps.get(qualified(topic), topic)

    def due(self, now_ns: int) -> list[Record]:
        """Every record whose play time is at or before ``now_ns``, in bag order."""
        return [r for r, _ in self.due_clocked(now_ns)]

    def due_clocked(self, now_ns: int) -> list[tuple[Record, int]]:
        """``due``, each record with the ``/clock`` time it plays at (its own pass's)."""
        if self.origin_ns is None:
            self.start(now_ns)
        out: list[tuple[Record, int]] = []
        while not self.finished:
            if self._next is None:
                if not self.cfg.loop:
                    self.finished = True
                    break
                # The next pass starts one poll period after this one's last record played.
                gap_ns = max(1, round(self.cfg.poll_period_s * 1e9))
                self.origin_ns = self.steady_for(self.last_bag_ns) + gap_ns
                self.loop_offset_ns += (
                    self.last_bag_ns - self.start_ns + max(1, round(gap_ns * self.cfg.rate))
                )
                self.last_bag_ns = self.start_ns
                self._begin_pass()
                if self._next is None:  # an empty selection never loops for ever
                    self.finished = True
                    break
                continue
            rec = self._next
            if self.steady_for(rec.t_ns) > now_ns:
                break
            out.append((rec, self.clock_ns(rec.t_ns)))
            self.last_bag_ns = rec.t_ns
            self._advance()
        return out
