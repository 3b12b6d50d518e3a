"""The clock master's ordering, driven without DDS: a stand-in node records what is published, in order."""

from __future__ import annotations

from std_msgs.msg import Float64

from cryocooler_ros.ros import lockstep

SAMPLE_NS = 600_000_000
CONTROL_NS = 1_200_000_000


class _Pub:
    def __init__(self, log: list, topic: str) -> None:
        self.log, self.topic_name = log, topic

    def publish(self, msg: bytes) -> None:
        self.log.append((self.topic_name, msg))

    def get_subscription_count(self) -> int:
        return 1


class _Quiet:
    def cancel(self) -> None: ...
    def reset(self) -> None: ...
    def info(self, *args, **kwargs) -> None: ...
    warning = error = info


class _Node:
    """What ClockMaster uses of an rclpy node."""

    def __init__(self) -> None:
        self.log: list[tuple[str, bytes]] = []

    def create_publisher(self, msg_type, topic, qos):
        return _Pub(self.log, topic)

    def create_subscription(self, msg_type, topic, callback, qos, raw=False):
        return self

    def get_publisher_count(self) -> int:
        return 1

    def create_timer(self, *args, **kwargs):
        return _Quiet()

    def get_logger(self):
        return _Quiet()

    def resolve_topic_name(self, topic: str) -> str:
        return topic


def test_work_after_ticks_runs_after_the_ticks_and_before_the_next_advance_and_is_announced():
    node = _Node()
    events: list[str] = []
    master = None

    def advance(t_ns: int) -> None:
        events.append(f"advance {t_ns}")
        if t_ns % CONTROL_NS == 0:
            master.after_ticks(lambda: (events.append(f"state {t_ns}"), state.publish(b"s")), announce=(state,))

    master = lockstep.ClockMaster(node, ["controller"], advance, lambda t: (t // SAMPLE_NS + 1) * SAMPLE_NS,
                                  end_ns=2 * CONTROL_NS, ack_timeout_s=0)
    state = master.publisher(Float64, "/state")
    master._ack_callback(lockstep.encode("controller", "hello", {"t_ns": 0, "phase": 1, "next_ns": 0, "s:/state": 1}))
    master.started = True
    master._advance_to(0)
    master._begin_time(0)
    for t_ns in (0, CONTROL_NS, 2 * CONTROL_NS):
        tick = [lockstep.decode(m)[2] for topic, m in node.log if topic.endswith("/tick/controller")][-1]
        assert int(tick["t_ns"]) == t_ns
        assert tick["n:/state"] == str(t_ns // CONTROL_NS + 1)  # the deferred state is announced already
        topics = [topic for topic, _ in node.log]
        assert topics.index("/state", topics.index(lockstep.tick_topic("controller"))) > 0  # published after the tick
        node.log.clear()
        master._ack_callback(lockstep.encode("controller", "ack", {"t_ns": t_ns, "phase": 1,
                                                                    "next_ns": t_ns + CONTROL_NS}))
    assert master.ended
    assert events == ["advance 0", "state 0", "advance 600000000", "advance 1200000000", "state 1200000000",
                      "advance 1800000000", "advance 2400000000", "state 2400000000"]
