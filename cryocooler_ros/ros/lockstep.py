"""Lock-step simulated time: the plant is the clock master and no node can miss a sample.

Protocol (all on reliable topics; messages are ``std_msgs/String``, serialised by hand and published raw, one
text ``kind<TAB>sender<TAB>key=value<TAB>...``, so a tick costs no per-field message objects):

* Each participant (controller, load injector, gateway, recorder) sends ``hello`` on :data:`ACK_TOPIC` once all
  its subscriptions and publishers are matched, repeating on a wall-clock timer until the first tick arrives.
  ``hello`` carries its phase, whether it blocks time, and its first wake time.
* The plant, once every configured participant said hello, publishes its samples for time t, then ``tick`` (t,
  phase, and ``n:<topic>`` = how many messages have been published so far on each counted topic) on
  :data:`TICK_TOPIC`, one phase after the other (the gateway's phase 0 before the actuators' phase 1, so a
  telecommand forwarded at t takes effect at the actuators' sample at t), and ``/clock`` right after the first ticks
  (participants take their time from the tick, not from ``/clock``); what no actuator reads (its state) follows them
  (:meth:`ClockMaster.after_ticks`, announced by the ticks already).
* A participant that is due at t waits until it has received at least the announced number of messages on each
  counted topic it subscribes to, runs its work for t, then answers ``ack`` (t, phase, next wake time, and its own
  publish counts). Participants not due at t ignore the tick.
* The plant advances to the earliest next wake (or its own next sensor sample) only when every due *blocking*
  participant acknowledged and it has received every message those acks announce. Times at which only the plant
  has work (a sensor readout nobody samples at once) cost no round trip.
* A *non-blocking* participant (the recorder: it consumes everything and feeds nothing back) publishes no counted
  topic and has a static schedule; time goes on while it works, and its next tick waits for its previous ack,
  so it lags by at most one of its periods while its work overlaps with the rest of the graph.
* A *look-ahead* participant (the gateway) is non-blocking except at the ticks it asks for: each ack says
  (``block_next``) whether its next tick must block, because it will act on the actuators then (forward a
  telecommand or a decision). What it decides at t from telemetry therefore reaches the actuators at its next
  tick (t + its period), a stated look-ahead; a scheduled TC due at its next tick makes that tick blocking, so it
  still reaches the actuators' sample at its time. Its counted publications are announced by its ack (the plant
  has that ack before its next tick), and each of its ticks delivers exactly the messages the tick announced
  (later arrivals wait), so its work does not depend on how far it lags. At the final time it blocks, so the
  recording ends complete.

Determinism follows: what each node computes at t depends only on messages published before t, all of which it
is known to have received. In real-time mode the same :class:`Participant` API runs work on ROS timers.
"""

from __future__ import annotations

import math
import os
import struct
from collections import deque
from collections.abc import Callable
from time import perf_counter as _perf
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import String

from ..schedule import NS_PER_S, Schedule, to_s
from .qos import STREAM

TICK_TOPIC = "/cryocooler/sim/tick"  # one sub-topic per participant: /cryocooler/sim/tick/<name>
ACK_TOPIC = "/cryocooler/sim/ack"
HELLO_PERIOD_S = 0.02

__all__ = ["ACK_TOPIC", "TICK_TOPIC", "ClockMaster", "CountingPublisher", "Participant", "decode", "encode",
           "tick_topic"]

_LE_HEADER = b"\x00\x01\x00\x00"  # CDR encapsulation: little-endian, no options
#: Developer aid: with ``$CRYOCOOLER_LOCKSTEP_PROBE`` set the clock master logs, at the end, the wall time of the
#: tick-to-last-ack round trips per set of due participants and the time spent in ``advance``.
_PROBE: dict | None = {} if os.environ.get("CRYOCOOLER_LOCKSTEP_PROBE") else None


def tick_topic(name: str) -> str:
    """The tick topic of one participant (only due participants are woken)."""
    return f"{TICK_TOPIC}/{name}"


def encode(name: str, message: str, items: dict[str, Any]) -> bytes:
    """A lock-step message as the CDR bytes of a ``std_msgs/String``: kind ``message``, sender ``name``, items."""
    text = "\t".join([message, name, *(f"{k}={v}" for k, v in items.items())]).encode()
    return _LE_HEADER + struct.pack("<I", len(text) + 1) + text + b"\x00"


def decode(data: bytes) -> tuple[str, str, dict[str, str]]:
    """Inverse of :func:`encode`: ``(sender, kind, items)`` from the CDR bytes of a ``std_msgs/String``."""
    (n,) = struct.unpack_from("<I" if data[1] == 1 else ">I", data, 4)
    kind, name, *rest = data[8:8 + n - 1].decode().split("\t")
    return name, kind, dict(kv.partition("=")[::2] for kv in rest)


def counts_of(items: dict[str, str]) -> dict[str, int]:
    """The ``n:<topic>`` publish counts of a decoded message."""
    return {k[2:]: int(v) for k, v in items.items() if k.startswith("n:")}


def _next_after(schedule: Schedule, after_ns: int) -> int | None:
    """The earliest time >= ``after_ns`` at which ``schedule`` would run something, if nothing changes it."""
    times = []
    for p in schedule.periodic:
        t = p.next_ns
        if t < after_ns:
            t += -(-(after_ns - t) // p.period_ns) * p.period_ns
        times.append(t)
    for next_wake, _ in schedule.wake_sources:
        t = next_wake(after_ns - 1)
        if t is not None:
            times.append(t)
    return min(times) if times else None


class CountingPublisher:
    """A publisher that counts what it sent, for the lock-step's ``n:<topic>`` items."""

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: Any) -> None:
        self._pub = node.create_publisher(msg_type, topic, qos)
        self.topic = self._pub.topic_name
        self.count = 0
        self._precounted = 0  # announced by Participant.after_ack before being published

    def precount(self) -> None:
        """Count one message now that will be published later (announced in an ack before it is built)."""
        self.count += 1
        self._precounted += 1

    def publish(self, msg: Any) -> None:
        self._pub.publish(msg)
        if self._precounted:
            self._precounted -= 1
        else:
            self.count += 1

    def get_subscription_count(self) -> int:
        return self._pub.get_subscription_count()


class Participant:
    """Runs a node's periodic work either on ROS timers (real time) or on lock-step ticks (simulated time).

    Parameters
    ----------
    node
        The node.
    name
        Participant name, as listed in the plant's ``lockstep.participants`` parameter.
    lockstep
        True for lock-step simulated time.
    phase
        Order within one tick time: lower phases run first (gateway 0, actuators 1, recorder 2).
    blocking
        False for a participant nobody waits for (it must keep a static schedule: periodic tasks and wake sources
        that do not depend on what it receives); time goes on while it works.
    block_request
        Makes a non-blocking participant a *look-ahead* one (the gateway): called when it acknowledges a tick (and
        in its hello), it says whether its next tick must be blocking (it will act on the actuators then). A
        look-ahead participant may publish counted topics (announced by its ack, which the plant has before that
        participant's next tick), and each of its ticks delivers exactly the messages announced by that tick
        (later arrivals are held back), so its work stays deterministic while it lags. :attr:`tick_blocks` says,
        during a tick, whether the plant waits for it at this one.
    lag_ticks
        A non-blocking participant: how many of its ticks it may be behind (the plant ticks it ahead of its acks up to
        the wake times its last ack listed); keep ``lag_ticks`` times its period well inside the topics' history.
    """

    def __init__(self, node: Node, name: str, *, lockstep: bool, phase: int = 1, blocking: bool = True,
                 block_request: Callable[[], bool] | None = None, lag_ticks: int = 1) -> None:
        if blocking and block_request is not None:
            raise ValueError(f"{name}: block_request is for a non-blocking participant")
        self.node = node
        self.name = name
        self.lockstep = lockstep
        self.phase = phase
        self.blocking = blocking
        self.lag_ticks = max(1, int(lag_ticks))
        self._block_request = block_request
        self.tick_blocks = blocking  # look-ahead: what its last ack (or hello) requested for the next tick
        self._limit: dict[str, float] = {}  # look-ahead: per topic, how many messages the current tick announced
        self._delivered: dict[str, int] = {}
        self._held: dict[str, deque] = {}
        self._callbacks: dict[str, Callable[[Any], None]] = {}
        self.schedule = Schedule()
        self._publishers: list[CountingPublisher] = []
        self._received: dict[str, int] = {}
        self._expected_publishers: dict[str, int] = {}
        self._subs: list[tuple[str, Any]] = []
        self._pending: deque[tuple[int, dict[str, int]]] = deque()  # ticks received, run in order
        self._started = False
        self._last_tick_ns: int | None = None
        self._holds = 0
        self._ack_waiting: int | None = None
        self._after: list[Callable[[], None]] = []
        self._pending_t_ns: int | None = None
        self.now_ns = 0
        if lockstep:
            self._tick_sub = node.create_subscription(String, tick_topic(name), self._tick_callback, STREAM,
                                                      raw=True)
            self._ack_pub = node.create_publisher(String, ACK_TOPIC, STREAM)
            wall = Clock(clock_type=ClockType.STEADY_TIME)
            self._hello_timer = node.create_timer(HELLO_PERIOD_S, self._hello_callback, clock=wall)

    # -- wiring -------------------------------------------------------------------------------------------
    def publisher(self, msg_type: Any, topic: str, qos: Any = STREAM) -> CountingPublisher:
        """A counted publisher (its messages are announced to the lock-step)."""
        if self.lockstep and not self.blocking and self._block_request is None:
            raise ValueError(f"{self.name}: a non-blocking participant cannot announce messages")
        pub = CountingPublisher(self.node, msg_type, topic, qos)
        self._publishers.append(pub)
        return pub

    def subscription(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: Any = STREAM, *, expected: int = 1,
        raw: bool = False,
    ) -> Any:
        """A counted subscription: a due tick waits until every announced message on it has arrived.

        ``expected`` is how many publishers must be matched before this participant says hello.
        """
        full = self.node.resolve_topic_name(topic)
        self._received[full] = 0
        self._expected_publishers[full] = expected
        received = self._received
        gated = self.lockstep and self._block_request is not None
        if gated:
            self._limit[full] = 0.0  # nothing is delivered before the first tick says how much
            self._delivered[full] = 0
            self._held[full] = deque()
            self._callbacks[full] = callback
        held, limit, delivered = self._held.get(full), self._limit, self._delivered

        def counted(msg: Any) -> None:
            received[full] += 1
            if gated and (held or received[full] > limit[full]):
                held.append(msg)  # announced by a later tick than the one being worked on: deliver it then
            else:
                if gated:
                    delivered[full] += 1
                callback(msg)
            if self._pending:
                self._try_run_pending()

        sub = self.node.create_subscription(msg_type, topic, counted, qos, raw=raw)
        self._subs.append((full, sub))
        return sub

    def every(self, period_s: float, callback: Callable[[float], None]) -> None:
        """Run ``callback(t_s)`` every ``period_s`` of the node's time (sim or real)."""
        if self.lockstep:
            self.schedule.every(period_s, callback)
        else:
            self.node.create_timer(period_s, lambda: callback(self.time_s()))

    def add_wake_source(self, next_wake: Callable[[int], int | None], on_wake: Callable[[float], None]) -> None:
        """A dynamic wake time (lock-step only; in real time the owner uses its own timers)."""
        self.schedule.add_wake_source(next_wake, on_wake)

    @property
    def in_tick(self) -> bool:
        """True while this participant's work for a lock-step tick runs."""
        return self._pending_t_ns is not None

    def time_s(self) -> float:
        """The current time: the tick being processed (lock-step) or the node clock."""
        if self.lockstep:
            return to_s(self.now_ns)
        return self.node.get_clock().now().nanoseconds / NS_PER_S

    def after_ack(self, work: Callable[[], None], announce: tuple[CountingPublisher, ...] = ()) -> None:
        """Run ``work()`` right after this tick's ack (building and publishing telemetry nobody in the loop reads).

        ``announce``: counted publishers on which ``work`` publishes exactly one message each; the ack announces
        them already, so a recorder still waits for them. Outside a lock-step tick ``work`` runs at once.
        """
        if not self.lockstep or self._pending_t_ns is None:
            work()
            return
        for pub in announce:
            pub.precount()
        self._after.append(work)

    def _send_ack(self, t_ns: int) -> None:
        self._ack_pub.publish(encode(self.name, "ack", self._ack_items(t_ns)))
        after, self._after = self._after, []
        for work in after:
            work()

    def hold(self) -> None:
        """Delay this tick's ack until :meth:`release` (e.g. until a service call made in the tick returns)."""
        self._holds += 1

    def release(self) -> None:
        """Undo one :meth:`hold`; the pending ack goes out when none is left."""
        self._holds = max(0, self._holds - 1)
        if self._holds == 0 and self._ack_waiting is not None:
            t_ns, self._ack_waiting = self._ack_waiting, None
            self._send_ack(t_ns)
            if self._pending:
                self._try_run_pending()

    def notify_wake_changed(self) -> None:
        """Tell the plant that a wake time changed outside a tick (e.g. a pulse commanded by service)."""
        if self.lockstep and self._started:
            self._ack_pub.publish(encode(self.name, "wake", self._ack_items(self._last_tick_ns or 0)))

    # -- protocol -----------------------------------------------------------------------------------------
    def _matched(self) -> bool:
        if self._tick_sub.get_publisher_count() < 1 or self._ack_pub.get_subscription_count() < 1:
            return False
        return all(sub.get_publisher_count() >= self._expected_publishers[full] for full, sub in self._subs)

    def _ack_items(self, t_ns: int) -> dict[str, Any]:
        nxt = self.schedule.next_due_ns(t_ns + 1) if self._started else self.schedule.next_due_ns(0)
        items: dict[str, Any] = {"t_ns": t_ns, "phase": self.phase, "next_ns": "" if nxt is None else nxt}
        if not self.blocking:
            ahead: list[int] = []  # its static schedule's wakes after nxt: the plant may tick it that far ahead
            t = nxt
            while t is not None and len(ahead) < self.lag_ticks:
                t = _next_after(self.schedule, t + 1)
                if t is not None:
                    ahead.append(t)
            items["blocking"] = 0
            items["ahead_ns"] = ",".join(str(a) for a in ahead)
            if self._block_request is not None:
                self.tick_blocks = bool(self._block_request())
                items["lookahead"] = 1
                items["block_next"] = int(self.tick_blocks)
        for pub in self._publishers:
            items["n:" + pub.topic] = pub.count
        return items

    def _hello_callback(self) -> None:
        if self._started:
            self._hello_timer.cancel()
            return
        if self._matched():
            items = self._ack_items(0)
            # For the plant's start: what this participant reads, and how many readers each of its writers matched.
            items.update({"s:" + full: 1 for full, _ in self._subs})
            items.update({"m:" + pub.topic: pub.get_subscription_count() for pub in self._publishers})
            self._ack_pub.publish(encode(self.name, "hello", items))
        else:
            self.node.get_logger().info("lock-step: waiting for the plant and my peers to match",
                                        throttle_duration_sec=2.0)

    def _tick_callback(self, data: bytes) -> None:
        _, _, items = decode(data)
        t_ns, phase = int(items["t_ns"]), int(items["phase"])
        if not self._started:
            self._started = True
            self._hello_timer.cancel()
        if phase != self.phase or self.name not in items.get("due", "").split(","):
            return
        counts = counts_of(items)
        if items.get("join") == self.name:
            # Joined a running graph (e.g. restarted after a crash): what was published before is history.
            for topic, n in counts.items():
                if topic in self._received:
                    self._received[topic] = max(self._received[topic], n)
            for topic, held in self._held.items():  # look-ahead: what arrived while joining is history too
                self._delivered[topic] = self._received[topic]
                self._limit[topic] = math.inf
                while held:
                    self._callbacks[topic](held.popleft())
        self._pending.append((t_ns, counts))
        self._try_run_pending()

    def _try_run_pending(self) -> None:
        """Run the received ticks in order, each once its announced messages are in and the previous one acked (a
        look-ahead participant may have several queued: time goes on while it works)."""
        received = self._received
        while self._pending and self._ack_waiting is None:
            t_ns, counts = self._pending[0]
            for topic, n in counts.items():
                if received.get(topic, n) < n:
                    return
            self._pending.popleft()
            self.now_ns = t_ns
            self._last_tick_ns = t_ns
            self._pending_t_ns = t_ns
            if self._held:
                self._deliver_announced(counts)
            try:
                self.schedule.run_due(t_ns)
            finally:
                self._pending_t_ns = None
            if self._holds:
                self._ack_waiting = t_ns
            else:
                self._send_ack(t_ns)


    def _deliver_announced(self, counts: dict[str, int]) -> None:
        """Look-ahead: hand the node exactly the messages this tick announced (in order); hold back the rest."""
        for topic, held in self._held.items():
            n = counts.get(topic, math.inf)  # a topic no tick counts is delivered as it comes
            self._limit[topic] = n
            callback = self._callbacks[topic]
            while held and self._delivered[topic] < n:
                self._delivered[topic] += 1
                callback(held.popleft())


class ClockMaster:
    """The plant's side of the lock-step: publishes ticks, collects acks, decides when time advances.

    Parameters
    ----------
    node
        The plant node.
    participants
        Names that must say hello before time starts.
    advance
        ``f(t_ns) -> None``: bring the plant to ``t_ns`` and publish its samples for it.
    own_wake
        ``f(t_ns) -> int``: the plant's next own sample time strictly after ``t_ns``.
    end_ns
        Stop at this time (None: run forever); ``on_end()`` is called once then.
    rate
        Real-time factor to pace at (0: as fast as possible).
    settle_s
        Extra wall time to wait, once every participant said hello and every counted writer matched the readers the
        participants announced, before the first tick (the start is already one check period after that: the matches
        are what makes it safe, this is only a margin).
    """

    def __init__(
        self,
        node: Node,
        participants: list[str],
        advance: Callable[[int], None],
        own_wake: Callable[[int], int],
        *,
        end_ns: int | None = None,
        rate: float = 0.0,
        settle_s: float = 0.0,
        on_end: Callable[[], None] | None = None,
        ack_timeout_s: float = 10.0,
    ) -> None:
        self.node = node
        self.participants = list(participants)
        self.ack_timeout_s = ack_timeout_s
        self.lost: set[str] = set()
        self._joining: set[str] = set()
        self._watchdog = None
        self._watchdog_key: tuple[int, int] | None = None
        if _PROBE is not None:
            def timed_advance(t_ns: int, _advance=advance) -> None:
                t0 = _perf()
                _advance(t_ns)
                _PROBE["advance_s"] = _PROBE.get("advance_s", 0.0) + _perf() - t0
            advance = timed_advance
        self._advance = advance
        self._own_wake = own_wake
        self.end_ns = end_ns
        self.rate = rate
        self.settle_s = settle_s
        self.on_end = on_end
        self._publishers: list[CountingPublisher] = []
        self._after: list[Callable[[], None]] = []  # see after_ticks
        self._received: dict[str, int] = {}
        self._subs: list[tuple[str, Any]] = []
        self._phase: dict[str, int] = {}
        self._next: dict[str, int | None] = {}
        self._ahead: dict[str, list[int]] = {}  # non-blocking participant -> its known wakes after _next
        self._blocking: dict[str, bool] = {}
        self._lookahead: set[str] = set()  # non-blocking participants that may ask for a blocking next tick
        self._block_next: dict[str, bool] = {}
        self._outstanding: dict[str, list[int]] = {}  # non-blocking participant -> its unacknowledged ticks' times

        self._lag_wait = False  # a due non-blocking participant has not acknowledged its previous tick yet
        self._peer_counts: dict[str, dict[str, int]] = {}
        self._announced: dict[str, int] = {}  # topic -> messages announced by the participants' acks
        self._awaiting: set[str] = set()
        self._t_ns = 0
        self._cur_phase = -1
        self.started = False
        self.ended = False
        self.ticks = 0
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._t0_wall_ns = 0
        self._timer = None
        self._tick_pubs = {n: node.create_publisher(String, tick_topic(n), STREAM) for n in participants}
        from rosgraph_msgs.msg import Clock as ClockMsg

        self._clock_due = False
        # Counted, so the recorder's syncs (and its final one) have every /clock published before them.
        self._clock_pub = self.publisher(ClockMsg, "/clock", STREAM)
        self._ack_sub = node.create_subscription(String, ACK_TOPIC, self._ack_callback, STREAM, raw=True)
        self._start_timer = node.create_timer(HELLO_PERIOD_S, self._start_check, clock=self._wall)
        self._all_hello_at: int | None = None
        self._hello_items: dict[str, dict[str, str]] = {}
        self._reads: dict[str, set[str]] = {}  # participant -> the counted topics it subscribes to (from its hello)

    @property
    def t_ns(self) -> int:
        return self._t_ns

    def after_ticks(self, work: Callable[[], None], announce: tuple[CountingPublisher, ...] = ()) -> None:
        """From ``advance``: run ``work()`` once the current time's first ticks are out, so it overlaps with the
        participants' work (publishing what no participant waits for at once, e.g. the plant's state).

        ``announce``: counted publishers on which ``work`` publishes exactly one message each; the ticks announce them
        already, so whoever reads them still waits for them. ``work`` always runs before the next advance.
        """
        for pub in announce:
            pub.precount()
        self._after.append(work)

    def _run_after(self) -> None:
        after, self._after = self._after, []
        for work in after:
            work()

    def _advance_to(self, t_ns: int) -> None:
        self._run_after()  # the previous time's deferred work, if no tick went out then
        self._advance(t_ns)

    def publisher(self, msg_type: Any, topic: str, qos: Any = STREAM) -> CountingPublisher:
        pub = CountingPublisher(self.node, msg_type, topic, qos)
        self._publishers.append(pub)
        return pub

    def subscription(self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: Any = STREAM) -> Any:
        full = self.node.resolve_topic_name(topic)
        self._received[full] = 0
        received = self._received

        def counted(msg: Any) -> None:
            received[full] += 1
            callback(msg)
            if self.started and not self._awaiting:
                self._try_advance()

        sub = self.node.create_subscription(msg_type, topic, counted, qos)
        self._subs.append((full, sub))
        return sub

    # -- start ----------------------------------------------------------------------------------------------
    def _start_check(self) -> None:
        if self.started:
            self._start_timer.cancel()
            return
        missing = [n for n in self.participants if n not in self._phase]
        unmatched = [t for t, sub in self._subs if sub.get_publisher_count() < 1]
        if not missing and not unmatched:
            unmatched = self._unmatched_writers()
        if missing or unmatched:
            self._all_hello_at = None
            self.node.get_logger().info(
                f"lock-step: waiting for hello from {missing or 'nobody'}, publishers of {unmatched or 'nothing'}",
                throttle_duration_sec=2.0)
            return
        now = self._wall.now().nanoseconds
        if self._all_hello_at is None:
            self._all_hello_at = now
            return
        if now - self._all_hello_at < self.settle_s * NS_PER_S:
            return
        self._start_timer.cancel()
        self.started = True
        self._t0_wall_ns = now
        self._advance_to(0)
        self._begin_time(0)

    def _unmatched_writers(self) -> list[str]:
        """Counted topics whose writer has not yet matched every reader the participants announced (DDS matches the
        two sides of a pair independently; a message written before the writer side matched would be lost)."""
        expected: dict[str, int] = {full: 1 for full, _ in self._subs}
        for items in self._hello_items.values():
            for key in items:
                if key.startswith("s:"):
                    expected[key[2:]] = expected.get(key[2:], 0) + 1
        short = [f"{key[2:]} ({name})" for name, items in self._hello_items.items() for key, v in items.items()
                 if key.startswith("m:") and int(v) < expected.get(key[2:], 0)]
        short += [pub.topic for pub in self._publishers if pub.get_subscription_count() < expected.get(pub.topic, 0)]
        short += [tick_topic(n) for n, pub in self._tick_pubs.items() if pub.get_subscription_count() < 1]
        return short

    # -- acks -----------------------------------------------------------------------------------------------
    def _ack_callback(self, data: bytes) -> None:
        name, kind, items = decode(data)
        if name not in self.participants:
            return
        nxt = int(items["next_ns"]) if items.get("next_ns") else None
        ahead = [int(x) for x in items.get("ahead_ns", "").split(",") if x]
        if kind == "ack" and len(self._outstanding.get(name, ())) > 1:
            # an ack of an older tick while later ones are out: its wake list may reach further than the one held
            cur = self._next.get(name)
            self._ahead[name] = [x for x in ([] if nxt is None else [nxt]) + ahead if cur is not None and x > cur]
        else:
            self._next[name] = nxt
            self._ahead[name] = ahead
        if "block_next" in items:
            self._block_next[name] = items["block_next"] == "1"
        counts = counts_of(items)
        if counts != self._peer_counts.get(name):
            self._peer_counts[name] = counts
            self._recount()
        if kind == "hello":
            self._reads[name] = {k[2:] for k in items if k.startswith("s:")}
            if not self.started:
                self._hello_items[name] = items
            self._blocking[name] = items.get("blocking", "1") != "0"
            if items.get("lookahead") == "1":
                self._lookahead.add(name)
            if not self.started:
                self._phase[name] = int(items["phase"])
            elif name in self.lost or name not in self._phase:
                self.lost.discard(name)
                self._outstanding.pop(name, None)
                self._phase[name] = int(items["phase"])
                self._joining.add(name)
                self.node.get_logger().warning(f"lock-step: {name} (re)joined at t={self._t_ns / NS_PER_S:g} s")
            return
        if kind != "ack":
            return
        t_ack = int(items["t_ns"])
        if name in self._outstanding:
            pending = self._outstanding[name]
            if t_ack == pending[0]:
                pending.pop(0)
                if not pending:
                    del self._outstanding[name]
                if self._lag_wait:
                    self._lag_wait = False
                    if _PROBE is not None:
                        _PROBE["lag"] = _PROBE.get("lag", 0.0) + _perf() - _PROBE.pop("lag_at")
                        _PROBE["lag_n"] = _PROBE.get("lag_n", 0) + 1
                    self._next_phase()
            return
        if t_ack == self._t_ns and name in self._awaiting:
            self._awaiting.discard(name)
            if not self._awaiting and _PROBE is not None:
                k = _PROBE["names"]
                d = _PROBE.setdefault("rt", {}).setdefault(k, [0, 0.0])
                d[0] += 1
                d[1] += _perf() - _PROBE["tick_at"]
            if not self._awaiting:
                self._try_advance()

    def _recount(self) -> None:
        totals: dict[str, int] = {}
        for peer in self._peer_counts.values():
            for topic, n in peer.items():
                totals[topic] = totals.get(topic, 0) + n
        self._announced = totals

    def _inputs_complete(self) -> bool:
        announced = self._announced
        return all(self._received[t] >= announced.get(t, 0) for t, _ in self._subs)

    # -- time -----------------------------------------------------------------------------------------------
    def _due(self, t_ns: int) -> list[str]:
        nxt = self._next
        return [n for n in self.participants
                if n in self._phase and nxt.get(n) is not None and nxt[n] <= t_ns]

    def _begin_time(self, t_ns: int) -> None:
        """At ``t_ns`` (plant already advanced): run the phases of the due participants (``/clock`` after the first).

        ``/clock`` goes out only at times some participant acts (not at the plant's own intermediate samples,
        which carry their time in their header): every ``use_sim_time`` tool wakes for each clock message.
        """
        self._t_ns = t_ns
        self._cur_phase = -1
        self._clock_due = True  # published right after the first phase's ticks (see _publish_clock)
        self._next_phase()

    def _publish_clock(self) -> None:
        """``/clock`` for the current time, once, right after its first ticks.

        No participant reads ``/clock`` in lock-step (its time is its tick's), so the first round trip need not wait
        for this publication; it still precedes everything of a later time (nothing advances before it).
        """
        if self._clock_due:
            self._clock_due = False
            t_ns = self._t_ns
            self._clock_pub.publish(struct.pack("<4siI", _LE_HEADER, t_ns // NS_PER_S, t_ns % NS_PER_S))

    def _next_phase(self) -> None:
        due = self._due(self._t_ns)
        phases = sorted({self._phase[n] for n in due if self._phase[n] > self._cur_phase})
        if not phases:
            self._publish_clock()
            self._cur_phase = -1
            self._schedule_next_time()
            return
        phase = phases[0]
        names = [n for n in due if self._phase[n] == phase]
        if self._must_wait_for_lagging(names):
            self._publish_clock()
            self._run_after()
            self._lag_wait = True  # resumed by that participant's ack
            if _PROBE is not None:
                _PROBE["lag_at"] = _perf()
            self._arm_watchdog()
            return
        self._cur_phase = phase
        base: dict[str, Any] = {"t_ns": self._t_ns, "phase": phase, "due": ",".join(names)}
        totals = dict(self._announced)
        for pub in self._publishers:
            totals[pub.topic] = totals.get(pub.topic, 0) + pub.count
        awaiting = set()
        final = self.end_ns is not None and self._t_ns >= self.end_ns
        for name in names:
            reads = self._reads.get(name)  # a tick announces only what its participant reads
            items = dict(base)
            items.update({"n:" + topic: n for topic, n in totals.items() if reads is None or topic in reads})
            if name in self._joining:
                items["join"] = name
                self._joining.discard(name)
            self._tick_pubs[name].publish(encode("plant", "tick", items))
            lookahead = name in self._lookahead
            asked = lookahead and name not in self._outstanding and self._block_next.get(name)
            if self._blocking.get(name, True) or (lookahead and final) or asked:
                awaiting.add(name)  # a look-ahead participant blocks when it asked to, and at the end (complete TM)
            else:
                self._outstanding.setdefault(name, []).append(self._t_ns)
                known = self._ahead.get(name)  # its static schedule: known before its ack
                self._next[name] = known.pop(0) if known else None
        self._publish_clock()
        self._run_after()
        self._awaiting = awaiting
        if _PROBE is not None:
            _PROBE["tick_at"] = _perf()
            _PROBE["names"] = ",".join(sorted(awaiting))
        self.ticks += 1
        if awaiting:
            self._arm_watchdog()
        else:
            self._try_advance()

    def _must_wait_for_lagging(self, names: list[str]) -> bool:
        """Before the ticks of ``names`` at the current time: must a lagging (non-blocking) participant ack first?

        A non-blocking participant is ticked ahead of its acks as far as the wakes its last ack listed
        (``lag_ticks``), then waits. No actuator acts at t before a look-ahead participant has acknowledged every
        tick before its latest one (so its request for that one is known), nor before it acknowledged that one if
        it asked for it to block (it forwards to the actuators there).
        """
        for n in names:
            if self._outstanding.get(n) and not self._ahead.get(n):
                return True
        if not any(self._blocking.get(n, True) for n in names):
            return False  # no actuator in this phase
        for n in self._lookahead:
            pending = self._outstanding.get(n)
            if pending and (len(pending) > 1 or self._block_next.get(n, True)):
                return True
        return False

    def _arm_watchdog(self) -> None:
        """A participant that does not acknowledge within ``ack_timeout_s`` (wall) is declared lost.

        One timer, re-armed per phase (creating a timer per phase leaked memory over long runs).
        """
        if self.ack_timeout_s <= 0:
            return
        self._watchdog_key = (self._t_ns, self._cur_phase)
        if self._watchdog is None:
            self._watchdog = self.node.create_timer(self.ack_timeout_s, self._watchdog_fired, clock=self._wall)
        else:
            self._watchdog.reset()

    def _watchdog_fired(self) -> None:
        self._watchdog.cancel()
        if (self._t_ns, self._cur_phase) != self._watchdog_key:
            return
        if self._lag_wait:
            silent = sorted(self._outstanding)
        elif self._awaiting:
            silent = sorted(self._awaiting)
        else:
            return
        for name in silent:
            self.lost.add(name)
            self._phase.pop(name, None)
            self._next.pop(name, None)
            self._outstanding.pop(name, None)
            if self._peer_counts.pop(name, None) is not None:
                self._recount()
            self.node.get_logger().error(
                f"lock-step: {name} did not acknowledge t={self._t_ns / NS_PER_S:g} s within "
                f"{self.ack_timeout_s:g} s; continuing without it")
        self._awaiting.clear()
        if self._lag_wait:
            self._lag_wait = False
            self._next_phase()
        else:
            self._try_advance()

    def _try_advance(self) -> None:
        if self._awaiting or self._lag_wait or self.ended:
            return
        if not self._inputs_complete():
            if _PROBE is not None and "inputs_at" not in _PROBE:
                _PROBE["inputs_at"] = _perf()
            return
        if _PROBE is not None and "inputs_at" in _PROBE:
            _PROBE["inputs"] = _PROBE.get("inputs", 0.0) + _perf() - _PROBE.pop("inputs_at")
            _PROBE["inputs_n"] = _PROBE.get("inputs_n", 0) + 1
        if self._cur_phase >= 0:
            self._next_phase()

    def _schedule_next_time(self) -> None:
        """All phases at the current time are done: move to the earliest next wake.

        Times at which no participant is due (the plant's own samples) are passed through without a round trip.
        """
        while True:
            wakes = [t for t in self._next.values() if t is not None and t > self._t_ns]
            t_next = min([self._own_wake(self._t_ns), *wakes])
            if self.end_ns is not None and t_next > self.end_ns:
                self._finish()
                return
            if self.rate > 0:
                due_wall = self._t0_wall_ns + t_next / self.rate
                now = self._wall.now().nanoseconds
                if due_wall > now:
                    self._pace(t_next, (due_wall - now) / NS_PER_S)
                    return
            self._advance_to(t_next)
            self._t_ns = t_next
            if self._due(t_next):
                self._begin_time(t_next)
                return

    def _pace(self, t_next: int, delay_s: float) -> None:
        """Wait (wall clock) before advancing to ``t_next``, for a real-time factor ``rate``."""
        self._run_after()  # not held back by the wait
        self._pace_target = t_next
        if self._timer is None:
            self._timer = self.node.create_timer(max(delay_s, 1e-4), self._pace_fired, clock=self._wall)
        else:
            self._timer.timer_period_ns = int(max(delay_s, 1e-4) * NS_PER_S)
            self._timer.reset()

    def _pace_fired(self) -> None:
        self._timer.cancel()
        t_next = self._pace_target
        self._advance_to(t_next)
        self._t_ns = t_next
        if self._due(t_next):
            self._begin_time(t_next)
        else:
            self._schedule_next_time()

    def _finish(self) -> None:
        self._run_after()
        if _PROBE is not None:
            self.node.get_logger().warning(
                f"probe: {_PROBE.get('rt')} advance {_PROBE.get('advance_s')} lag-wait {_PROBE.get('lag')} "
                f"({_PROBE.get('lag_n')}) inputs-wait {_PROBE.get('inputs')} ({_PROBE.get('inputs_n')})")
        if not self.ended:
            self.ended = True
            if self.on_end:
                self.on_end()
