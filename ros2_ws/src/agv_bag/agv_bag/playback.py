"""The player's timing: which records are due at a given steady time, loops, offsets, remaps.

Time is passed in (steady nanoseconds), never read, so the schedule is tested without ROS. Bag
time ``b`` plays at steady time ``origin + (b - first - offset) / rate``; with ``loop`` the next
pass starts one poll period after the last record of the previous one. ``/clock`` never goes
back: each pass's clock runs on from where the last one ended (``clock_ns``), so sim-time nodes
see one monotonic time however often the bag loops.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from agv_bag.bagfile import Record, qualified, read_bag
from agv_bag.errors import BagError
from agv_common.config import param

__all__ = [
    'Lockstep',
    'Playback',
    'PlayerConfig',
    'clock_record_ns',
    'parse_lockstep',
    'parse_remaps',
]


@dataclass(frozen=True)
class PlayerConfig:
    bag: str = param('', 'bag directory (or .mcap/.db3 file) to play')
    rate: float = param(1.0, 'playback speed factor [1]', 0.01, 100.0)
    loop: bool = param(False, 'start again at the end')
    topics: list[str] = param([''], "topics to play ('' = all)")
    remap: list[str] = param([''], "'from:=to' topic renames applied at publishing")
    start_offset_s: float = param(0.0, 'skip this much of the bag from its start [s]', 0.0, 1e7)
    publish_clock: bool = param(
        True,
        'publish /clock with the bag time (for use_sim_time); false: the recorded /clock '
        "records are played instead (the recording's own sim steps, e.g. cart_sim's 0.02 s)",
    )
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
    lockstep_topics: list[str] = param(
        [''],
        "'TOPIC TYPE PERIOD_S' of nodes that answer each tick of /clock (multiples of the "
        "period; e.g. a controller's cmd_vel): /clock stops at a tick until it is answered, as "
        "cart_sim's lockstep did while recording ('' = none: wall-clock pacing only)",
    )
    lockstep_timeout_s: float = param(
        5.0,
        'wall time a silent lockstep participant is waited for; then it is left out until it '
        'answers again [s]',
        0.001,
        600.0,
    )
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


def clock_record_ns(data: bytes) -> int:
    """The time [ns] in a rosgraph_msgs/Clock record's CDR bytes (its header, then sec, nanosec)."""
    order = '<' if len(data) > 1 and data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(f'{order}iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def parse_lockstep(items: list[str]) -> dict[str, tuple[str, int]]:
    """``['cmd_vel geometry_msgs/msg/Twist 0.05']`` -> ``{'/cmd_vel': (type, period ns)}``."""
    out: dict[str, tuple[str, int]] = {}
    for item in items:
        if not item:
            continue
        parts = item.split()
        try:
            period_ns = round(float(parts[2]) * 1e9) if len(parts) == 3 else 0
        except ValueError:
            period_ns = 0
        if period_ns <= 0:
            msg = f"lockstep_topics entry {item!r}: expected 'TOPIC TYPE PERIOD_S', period > 0"
            raise BagError(msg)
        out[qualified(parts[0])] = (parts[1], period_ns)
    return out


class Lockstep:
    """The player's side of lockstep: the ``/clock`` tick each participant owes an answer for.

    While recording, cart_sim does not step past a tick of the controller (multiples of its
    period) until its cmd_vel for that tick arrived, so the recorded controller saw every tick
    on time however slow the host was. A replay paced by the wall clock alone hands a
    controller that was descheduled for 0.3 s a 0.3 s step (its speed ramp jumps ahead). Held
    here, the replayed controller sees its ticks as the recorded one did: ``/clock`` stops at the
    first value at or past the owed tick until an answer is heard. Times are ``/clock`` ns
    (answers are stamped with the clock the player last published); steady ns only bound the
    wait: a participant silent for ``timeout_ns`` there is left out until it answers again.
    """

    def __init__(self, periods_ns: dict[str, int], timeout_ns: int, start_clock_ns: int) -> None:
        self.periods_ns = dict(periods_ns)
        self.timeout_ns = timeout_ns
        self._heard = dict.fromkeys(periods_ns, start_clock_ns)
        self.absent: set[str] = set()
        self.timeouts = dict.fromkeys(periods_ns, 0)
        self.waits = 0
        self._waiting: tuple[int, int] | None = None  # (owed tick, steady ns since)

    def heard(self, topic: str, clock_ns: int) -> None:
        if topic in self._heard:
            self._heard[topic] = max(self._heard[topic], clock_ns)
            self.absent.discard(topic)

    def owed(self, topic: str) -> int:
        """The first tick (a multiple of the period) after the last answer [clock ns]."""
        p = self.periods_ns[topic]
        return (self._heard[topic] // p + 1) * p

    def limit(self, clock_now_ns: int, steady_ns: int) -> int | None:
        """The earliest owed tick [clock ns] (None: nobody to wait for), given the last
        published ``clock_now_ns``; a clock at or past it means waiting, and a wait longer than
        the timeout leaves that participant out."""
        owed = {t: self.owed(t) for t in self.periods_ns if t not in self.absent}
        if not owed:
            return None
        lim = min(owed.values())
        if clock_now_ns < lim:
            self._waiting = None
            return lim
        if self._waiting is None or self._waiting[0] != lim:
            self._waiting = (lim, steady_ns)
            self.waits += 1
        elif steady_ns - self._waiting[1] >= self.timeout_ns:
            for t, v in owed.items():
                if v == lim:
                    self.timeouts[t] += 1
                    self.absent.add(t)
            self._waiting = None
            return self.limit(clock_now_ns, steady_ns)
        return lim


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

    def hold(self, now_ns: int, bag_limit_ns: int) -> None:
        """Hold this pass's bag time at ``bag_limit_ns``: if steady time ``now_ns`` asks for
        more, the pass's origin moves on, so playing resumes from the limit with the recorded
        spacing (a wait is not made up by playing faster)."""
        if self.origin_ns is None:
            self.start(now_ns)
        if self.bag_time(now_ns) > bag_limit_ns:
            self.origin_ns = now_ns - int((bag_limit_ns - self.start_ns) / self.cfg.rate)

    def topic_out(self, topic: str) -> str:
        return self.remaps.get(qualified(topic), topic)

    def due(self, now_ns: int) -> list[Record]:
        """Every record whose play time is at or before ``now_ns``, in bag order."""
        return [r for r, _ in self.due_clocked(now_ns)]

    def due_clocked(
        self, now_ns: int, stop_at_clock_ns: int | None = None
    ) -> list[tuple[Record, int]]:
        """``due``, each record with the ``/clock`` time it plays at (its own pass's).

        ``stop_at_clock_ns``: a recorded ``/clock`` record at or past it is the last one played
        (and bag time is held there): a lockstep participant's tick is due there."""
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
            if (
                stop_at_clock_ns is not None
                and qualified(rec.topic) == '/clock'
                and clock_record_ns(rec.data) >= stop_at_clock_ns
            ):
                self.hold(now_ns, rec.t_ns)
                break
        return out
