"""Telecommand scripts: YAML lists of TCs at relative times and waits on telemetry conditions.

Format (every key checked; an unknown or missing key is refused naming the step and the key)::

    name: example                 # optional
    description: ...              # optional
    on_reject: stop               # default for TC steps: stop | continue
    steps:
      - {tc: mode, value: COOLDOWN, at_s: 0}         # at_s: seconds after the script started
      - wait: {until: "cold_tip_k - setpoint_k < 2", timeout_s: 3600}
      - wait: {until: "abs(cold_tip_k - setpoint_k) < 0.1", for_s: 60, timeout_s: 1800, on_timeout: stop}
      - {tc: setpoint_k, value: 145, after_s: 10, on_reject: continue}  # after_s: after the previous step ended
      - {tc: noop}                                    # no time key: right after the previous step

Conditions use a small grammar, never ``eval``: ``TERM OP OPERAND`` where TERM is ``channel``,
``channel - channel``, ``abs(channel)`` or ``abs(channel - channel)``, OP one of ``< <= > >= == !=`` and OPERAND
a number, a channel, ``true``/``false`` or a quoted string (``mode == 'IMAGING'``). Channels are the dictionary's
telemetry channels; a missing or null value makes the condition false.

:class:`ScriptRunner` is pure: ``step(time_s, telemetry)`` returns :class:`Action` s; a ``tc`` action must be sent by
the caller and its :class:`TcResult` handed back with :meth:`ScriptRunner.report` before the script goes on.
"""

from __future__ import annotations

import math
import operator
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..config import read_yaml
from ..errors import ConfigError
from .dictionary import TcTmDictionary, check_keys
from .verification import TcResult

__all__ = ["Action", "Condition", "ScriptRunner", "TcScript", "TcStep", "WaitStep", "load_script", "parse_condition",
           "parse_script"]

_OPS: Mapping[str, Callable[[Any, Any], bool]] = {
    "<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge, "==": operator.eq, "!=": operator.ne,
}
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_COND_RE = re.compile(
    rf"\s*(?:(?P<abs>abs)\s*\(\s*(?P<a1>{_NAME})\s*(?:-\s*(?P<a2>{_NAME})\s*)?\)"
    rf"|(?P<b1>{_NAME})\s*(?:-\s*(?P<b2>{_NAME})\s*)?)"
    rf"\s*(?P<op><=|>=|==|!=|<|>)\s*"
    rf"(?P<rhs>{_NUM}|true|false|'[^']*'|\"[^\"]*\"|{_NAME})\s*"
)
_RESULT_POLICIES = ("stop", "continue")


@dataclass(frozen=True)
class Condition:
    """``[abs](left [- minus]) op right``; ``right`` is a literal or, when ``right_is_channel``, a channel name."""

    text: str
    left: str
    minus: str | None
    use_abs: bool
    op: str
    right: float | bool | str
    right_is_channel: bool

    def channels(self) -> list[str]:
        """The telemetry channels the condition reads."""
        names = [self.left] + ([self.minus] if self.minus else [])
        return names + ([str(self.right)] if self.right_is_channel else [])

    def evaluate(self, telemetry: Mapping[str, Any]) -> bool:
        """True if the condition holds on ``telemetry``; false if a channel is missing, null or not finite."""
        left = telemetry.get(self.left)
        right = telemetry.get(str(self.right)) if self.right_is_channel else self.right
        if left is None or right is None:
            return False
        if self.minus is not None or self.use_abs:
            lhs = _num(left)
            if lhs is None:
                return False
            if self.minus is not None:
                sub = _num(telemetry.get(self.minus))
                if sub is None:
                    return False
                lhs -= sub
            left = abs(lhs) if self.use_abs else lhs
        if isinstance(left, str) != isinstance(right, str):
            return False
        if not isinstance(left, str) and (_num(left) is None or _num(right) is None):
            return False
        try:
            return bool(_OPS[self.op](left, right))
        except TypeError:
            return False


def _num(value: Any) -> float | None:
    if not isinstance(value, (int, float)):
        return None
    out = float(value)
    return out if math.isfinite(out) else None


def parse_condition(text: Any, channels: Sequence[str] | None = None, where: str = "condition") -> Condition:
    """Parse a condition string (grammar in the module docstring); ``channels`` restricts the names."""
    if not isinstance(text, str):
        raise ConfigError(f"{where}: expected a condition string, got {text!r}")
    m = _COND_RE.fullmatch(text)
    if not m:
        raise ConfigError(f"{where}: cannot parse {text!r}; expected e.g. 'abs(cold_tip_k - setpoint_k) < 0.1'")
    use_abs = m["abs"] is not None
    left, minus = (m["a1"], m["a2"]) if use_abs else (m["b1"], m["b2"])
    raw = m["rhs"]
    right: float | bool | str
    is_channel = False
    if re.fullmatch(_NUM, raw):
        right = float(raw)
    elif raw in ("true", "false"):
        right = raw == "true"
    elif raw[0] in "'\"":
        right = raw[1:-1]
    else:
        right, is_channel = raw, True
    cond = Condition(text, left, minus, use_abs, m["op"], right, is_channel)
    if channels is not None:
        bad = [c for c in cond.channels() if c not in channels]
        if bad:
            raise ConfigError(f"{where}: unknown telemetry channel(s) {', '.join(bad)} in {text!r}")
    if isinstance(right, str) and not is_channel and (minus or use_abs or m["op"] not in ("==", "!=")):
        raise ConfigError(f"{where}: a string compares only with == or != on a plain channel: {text!r}")
    return cond


@dataclass(frozen=True)
class TcStep:
    """Send TC ``tc`` with ``value`` at ``at_s`` after the start, or ``after_s`` after the previous step."""

    tc: str
    value: Any = None
    at_s: float | None = None
    after_s: float = 0.0
    on_reject: str = "stop"
    comment: str = ""


@dataclass(frozen=True)
class WaitStep:
    """Wait until ``until`` has held for ``for_s``; give up after ``timeout_s`` (``on_timeout`` stop/continue)."""

    until: Condition
    timeout_s: float
    for_s: float = 0.0
    on_timeout: str = "stop"
    comment: str = ""


@dataclass(frozen=True)
class TcScript:
    """A parsed script."""

    name: str
    description: str
    steps: tuple[TcStep | WaitStep, ...]


_TOP = {"name", "description", "on_reject", "steps"}
_TC_KEYS = {"tc", "value", "at_s", "after_s", "on_reject", "comment"}
_WAIT_STEP_KEYS = {"wait", "comment"}
_WAIT_KEYS = {"until", "for_s", "timeout_s", "on_timeout"}


def _seconds(entry: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float | None:
    value = entry.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{where}.{key}: expected a finite number of seconds >= 0, got {value!r}")
    return float(value)


def _policy(entry: Mapping[str, Any], key: str, where: str, default: str) -> str:
    value = entry.get(key, default)
    if value not in _RESULT_POLICIES:
        raise ConfigError(f"{where}.{key}: expected stop or continue, got {value!r}")
    return value


def _comment(entry: Mapping[str, Any], where: str) -> str:
    value = entry.get("comment", "")
    if not isinstance(value, str):
        raise ConfigError(f"{where}.comment: expected a string, got {value!r}")
    return value


def parse_script(data: Any, dictionary: TcTmDictionary | None = None, source: str = "<script>") -> TcScript:
    """Validate a parsed script document; with ``dictionary``, TC names and channels are checked against it."""
    check_keys(data, _TOP, {"steps"}, source)
    default_reject = _policy(data, "on_reject", source, "stop")
    steps_raw = data["steps"]
    if not isinstance(steps_raw, list) or not steps_raw:
        raise ConfigError(f"{source}.steps: expected a non-empty list")
    channels = list(dictionary.telemetry) if dictionary else None
    steps: list[TcStep | WaitStep] = []
    for i, entry in enumerate(steps_raw):
        where = f"{source}: steps[{i}]"
        if isinstance(entry, Mapping) and "wait" in entry:
            check_keys(entry, _WAIT_STEP_KEYS, {"wait"}, where)
            w = entry["wait"]
            check_keys(w, _WAIT_KEYS, {"until", "timeout_s"}, f"{where}.wait")
            until = parse_condition(w["until"], channels, f"{where}.wait.until")
            steps.append(WaitStep(until, _seconds(w, "timeout_s", f"{where}.wait"),
                                  _seconds(w, "for_s", f"{where}.wait", 0.0),
                                  _policy(w, "on_timeout", f"{where}.wait", "stop"), _comment(entry, where)))
            continue
        check_keys(entry, _TC_KEYS, {"tc"}, where)
        name = entry["tc"]
        if not isinstance(name, str) or (dictionary is not None and name not in dictionary.telecommands):
            known = f"; known: {', '.join(dictionary.telecommands)}" if dictionary else ""
            raise ConfigError(f"{where}.tc: unknown telecommand {name!r}{known}")
        if "at_s" in entry and "after_s" in entry:
            raise ConfigError(f"{where}: give at_s or after_s, not both")
        steps.append(TcStep(name, entry.get("value"), _seconds(entry, "at_s", where),
                            _seconds(entry, "after_s", where, 0.0), _policy(entry, "on_reject", where, default_reject),
                            _comment(entry, where)))
    name = data.get("name", "")
    description = data.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise ConfigError(f"{source}: name and description must be strings")
    return TcScript(name, description, tuple(steps))


def load_script(path: str | os.PathLike[str], dictionary: TcTmDictionary | None = None) -> TcScript:
    """Read and validate a TC script file."""
    return parse_script(read_yaml(path), dictionary, str(path))


@dataclass(frozen=True)
class Action:
    """What the runner asks for or reports.

    ``kind``: ``tc`` (send ``command`` with ``value``, then :meth:`ScriptRunner.report`), ``tc_result``,
    ``wait_started``, ``wait_done``, ``wait_timeout``, ``done`` (``ok`` says whether the script completed).
    """

    kind: str
    step: int
    time_s: float
    message: str
    command: str | None = None
    value: Any = None
    ok: bool = True


class ScriptRunner:
    """Steps a :class:`TcScript` on any clock: ``step(time_s, telemetry)``, ``report(result)``.

    The first :meth:`step` call starts the script (its time is t = 0 for ``at_s``).
    """

    def __init__(self, script: TcScript) -> None:
        self.script = script
        self.index = 0
        self.start_s: float | None = None
        self.step_start_s: float | None = None
        self.pending: TcStep | None = None
        self.true_since_s: float | None = None
        self.done = False
        self.ok = True
        self.results: list[TcResult] = []
        self._wait_announced = False

    def _finish(self, t: float, ok: bool, message: str) -> Action:
        self.done, self.ok = True, ok
        return Action("done", self.index, t, message, ok=ok)

    def step(self, time_s: float, telemetry: Mapping[str, Any]) -> list[Action]:
        """Advance to ``time_s``; returns the actions due (at most one ``tc``, which blocks until reported)."""
        if self.done or self.pending is not None:
            return []
        t = float(time_s)
        if self.start_s is None:
            self.start_s = self.step_start_s = t
        actions: list[Action] = []
        while self.index < len(self.script.steps):
            step = self.script.steps[self.index]
            if isinstance(step, TcStep):
                due = self.start_s + step.at_s if step.at_s is not None else self.step_start_s + step.after_s
                if t < due:
                    return actions
                self.pending = step
                shown = "" if step.value is None else f" {step.value}"
                actions.append(Action("tc", self.index, t, f"send {step.tc}{shown}", step.tc, step.value))
                return actions
            if not self._wait_announced:
                self._wait_announced = True
                self.true_since_s = None
                actions.append(Action("wait_started", self.index, t, f"wait until {step.until.text}"
                                      + (f" for {step.for_s:g} s" if step.for_s else "")
                                      + f" (timeout {step.timeout_s:g} s)"))
            if step.until.evaluate(telemetry):
                if self.true_since_s is None:
                    self.true_since_s = t
                if t - self.true_since_s >= step.for_s:
                    actions.append(Action("wait_done", self.index, t, f"{step.until.text} held for "
                                          f"{t - self.true_since_s:g} s after {t - self.step_start_s:g} s"))
                    self._next(t)
                    continue
            else:
                self.true_since_s = None
            if t - self.step_start_s >= step.timeout_s:
                actions.append(Action("wait_timeout", self.index, t, f"timeout after {t - self.step_start_s:g} s "
                                      f"waiting for {step.until.text}", ok=False))
                if step.on_timeout == "stop":
                    actions.append(self._finish(t, False, f"stopped: wait of step {self.index} timed out"))
                    return actions
                self.ok = False
                self._next(t)
                continue
            return actions
        actions.append(self._finish(t, self.ok, "script completed" if self.ok else "script completed with failures"))
        return actions

    def may_send_by(self, time_s: float) -> bool:
        """Whether :meth:`step` could ask for a TC at or before ``time_s`` (a wait may end at any step: True)."""
        if self.done:
            return False
        if self.pending is not None or self.start_s is None:
            return True
        if self.index >= len(self.script.steps):
            return False
        step = self.script.steps[self.index]
        if isinstance(step, TcStep):
            due = self.start_s + step.at_s if step.at_s is not None else self.step_start_s + step.after_s
            return time_s >= due
        return True

    def _next(self, t: float) -> None:
        self.index += 1
        self.step_start_s = t
        self._wait_announced = False
        self.true_since_s = None

    def report(self, result: TcResult, time_s: float) -> list[Action]:
        """Hand back the verification of the pending ``tc`` action; a rejection with on_reject stop ends the script."""
        if self.pending is None:
            raise ConfigError("report() without a pending TC")
        step, self.pending = self.pending, None
        self.results.append(result)
        verdict = "accepted" if result.accepted else f"rejected: {result.reason}"
        actions = [Action("tc_result", self.index, time_s, f"TC #{result.sequence} {result.command} {verdict}",
                          result.command, result.value, result.accepted)]
        if not result.accepted:
            if step.on_reject == "stop":
                actions.append(self._finish(time_s, False, f"stopped: step {self.index} ({step.tc}) rejected"))
                return actions
            self.ok = False
        self._next(time_s)
        return actions

    def run_step(self, time_s: float, telemetry: Mapping[str, Any],
                 submit: Callable[[str, Any], TcResult]) -> list[Action]:
        """Convenience: :meth:`step`, sending every due TC through ``submit`` and reporting it, until blocked."""
        out: list[Action] = []
        while True:
            actions = self.step(time_s, telemetry)
            out += actions
            tcs = [a for a in actions if a.kind == "tc"]
            if not tcs:
                return out
            out += self.report(submit(tcs[0].command, tcs[0].value), time_s)
            if self.done:
                return out
