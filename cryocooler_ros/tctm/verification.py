"""Telecommand verification and dispatch (F Prime command dispatcher / PUS service 1).

:class:`TcDispatcher` answers every telecommand exactly once with a :class:`TcResult`: a sequence number (every
TC gets one, accepted or not), accepted or rejected, a response code and a reason. Checks, in order:

1. ``UNKNOWN``        the name is not a string naming a telecommand of the dictionary;
2. ``FORMAT_ERROR``   wrong argument type: a value for a TC that takes none, no value, a bool or an empty / non-numeric
   string for a float, a non-string for an enum, an enum string that is not one of the choices;
3. ``NOT_FINITE``     NaN or ±inf (also as strings ``"nan"``, ``"inf"``, or a number too large for a float);
4. ``OUT_OF_RANGE``   outside the dictionary's range (inclusive unless marked exclusive);
5. ``MODE_ERROR``     not allowed in the current mode;
6. ``EXECUTION_ERROR`` refused by the handler (transition not in the table, cross-field check), which raises
   :class:`TcRejected` before changing anything.

A rejected TC changes nothing but the sequence number and the rejected counter. Every verdict is also emitted as a
``TC_ACCEPTED`` / ``TC_REJECTED`` event through the ``emit`` callback.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from .dictionary import TcDef, TcTmDictionary

__all__ = ["CODES", "TcDispatcher", "TcRejected", "TcResult", "parse_argument"]

CODES: tuple[str, ...] = ("OK", "UNKNOWN", "FORMAT_ERROR", "NOT_FINITE", "OUT_OF_RANGE", "MODE_ERROR",
                          "EXECUTION_ERROR")

_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_NONFINITE_RE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_MAX_NAME_IN_REASON = 40


@dataclass(frozen=True)
class TcResult:
    """The verification of one telecommand.

    ``value`` is the parsed argument (float, canonical enum string or ``None``) when accepted, ``None`` otherwise.
    """

    command: str
    accepted: bool
    reason: str
    sequence: int
    value: float | str | None = None
    code: str = "OK"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``command``, ``accepted``, ``reason``, ``sequence``, ``value``, ``code``)."""
        return asdict(self)


class TcRejected(Exception):  # noqa: N818 - a verdict, not an error of the program
    """Raised by a TC handler to refuse a verified TC; it must not have changed any state."""

    def __init__(self, reason: str, code: str = "EXECUTION_ERROR") -> None:
        super().__init__(reason)
        self.reason = reason
        self.code = code


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= _MAX_NAME_IN_REASON else text[: _MAX_NAME_IN_REASON - 3] + "..."


def parse_argument(tc: TcDef, raw: Any) -> float | str | None:
    """Convert ``raw`` to the argument of ``tc`` or raise :class:`TcRejected` with the code of the failed check."""
    if tc.kind == "none":
        if raw is not None:
            raise TcRejected(f"{tc.name} takes no argument, got {_short(raw)}", "FORMAT_ERROR")
        return None
    if raw is None:
        raise TcRejected(f"{tc.name} needs an argument: {tc.describe_argument()}", "FORMAT_ERROR")
    if tc.kind == "enum":
        return _parse_enum(tc, raw)
    value = _parse_float(tc, raw)
    lo_bad = value <= tc.min if tc.min_exclusive else value < tc.min
    hi_bad = value >= tc.max if tc.max_exclusive else value > tc.max
    if lo_bad or hi_bad:
        raise TcRejected(f"{tc.name} {value:g} is outside {tc.describe_argument()}", "OUT_OF_RANGE")
    return value


def _parse_enum(tc: TcDef, raw: Any) -> str:
    if isinstance(raw, bool):
        hint = " (YAML reads unquoted OFF/ON/YES/NO as booleans: quote it)"
        raise TcRejected(f"{tc.name} expects one of {tc.describe_argument()}, got bool {raw!r}{hint}", "FORMAT_ERROR")
    if not isinstance(raw, str):
        raise TcRejected(f"{tc.name} expects one of {tc.describe_argument()}, got {type(raw).__name__} "
                         f"{_short(raw)}", "FORMAT_ERROR")
    wanted = raw.strip().lower()
    for choice in tc.choices:
        if choice.lower() == wanted:
            return choice
    raise TcRejected(f"{tc.name} {_short(raw)} is not one of {tc.describe_argument()}", "FORMAT_ERROR")


def _parse_float(tc: TcDef, raw: Any) -> float:
    unit = "" if tc.unit in ("", "1") else f" in {tc.unit}"
    if isinstance(raw, str):
        text = raw.strip()
        if _NONFINITE_RE.fullmatch(text):
            raise TcRejected(f"{tc.name} {_short(raw)} is not finite; allowed {tc.describe_argument()}", "NOT_FINITE")
        if not _NUMBER_RE.fullmatch(text):
            what = "empty string" if not text else f"string {_short(raw)}"
            raise TcRejected(f"{tc.name} expects a number{unit}, got {what}", "FORMAT_ERROR")
        raw = text
    elif isinstance(raw, bool) or not isinstance(raw, numbers.Real) or type(raw).__name__ == "bool_":
        raise TcRejected(f"{tc.name} expects a number{unit}, got {type(raw).__name__} {_short(raw)}",
                         "FORMAT_ERROR")
    try:
        value = float(raw)
    except OverflowError:
        value = math.inf
    except (TypeError, ValueError):
        raise TcRejected(f"{tc.name} expects a number{unit}, got {_short(raw)}", "FORMAT_ERROR") from None
    if not math.isfinite(value):
        raise TcRejected(f"{tc.name} {_short(raw)} is not finite; allowed {tc.describe_argument()}", "NOT_FINITE")
    return value


Handler = Callable[[TcDef, "float | str | None"], "str | None"]
Emit = Callable[[str, dict[str, Any]], None]


class TcDispatcher:
    """Verifies telecommands against the dictionary and hands accepted ones to ``handler``.

    Parameters
    ----------
    dictionary : the TC/TM/event dictionary.
    mode : returns the current operating mode (for the allowed-modes check).
    handler : ``handler(tc, value) -> message | None`` applies a verified TC; it raises :class:`TcRejected` to
        refuse it (and then must have changed nothing). ``None`` accepts everything that passes verification.
    emit : ``emit(event_name, fields)`` receives ``TC_ACCEPTED`` / ``TC_REJECTED``; ``None`` keeps them in
        :attr:`events`.
    """

    def __init__(self, dictionary: TcTmDictionary, mode: Callable[[], str], handler: Handler | None = None,
                 emit: Emit | None = None) -> None:
        self.dictionary = dictionary
        self._mode = mode
        self._handler = handler
        self.events: list[tuple[str, dict[str, Any]]] = []
        self._emit = emit or (lambda name, fields: self.events.append((name, fields)))
        self.sequence = 0
        self.accepted = 0
        self.rejected = 0
        self.last: TcResult | None = None

    def reset_counters(self) -> tuple[int, int]:
        """Zero the accepted and rejected counters (the sequence number goes on); returns the old values."""
        old = (self.accepted, self.rejected)
        self.accepted = 0
        self.rejected = 0
        return old

    def verify(self, name: Any, raw_value: Any = None) -> tuple[TcDef, float | str | None]:
        """Checks 1-5 without side effects: the TC definition and parsed value, or :class:`TcRejected`."""
        if not isinstance(name, str) or name not in self.dictionary.telecommands:
            known = ", ".join(self.dictionary.telecommands)
            raise TcRejected(f"unknown command {_short(name)}; known: {known}", "UNKNOWN")
        tc = self.dictionary.telecommands[name]
        value = parse_argument(tc, raw_value)
        mode = self._mode()
        if mode not in tc.modes:
            raise TcRejected(f"{name} is not allowed in mode {mode} (allowed in {', '.join(tc.modes)})", "MODE_ERROR")
        return tc, value

    def submit(self, name: str, raw_value: object = None) -> TcResult:
        """Verify and execute one TC; always returns its :class:`TcResult`, never raises for bad input."""
        self.sequence += 1
        seq = self.sequence
        command = name if isinstance(name, str) else _short(name)
        try:
            tc, value = self.verify(name, raw_value)
            message = self._handler(tc, value) if self._handler else None
        except TcRejected as rej:
            self.rejected += 1
            result = TcResult(command, False, rej.reason, seq, None, rej.code)
            self._emit("TC_REJECTED", {"sequence": seq, "command": command, "code": rej.code, "reason": rej.reason})
        else:
            self.accepted += 1
            result = TcResult(command, True, message or "accepted", seq, value, "OK")
            shown = "" if value is None else (f" {value:g}" if isinstance(value, float) else f" {value}")
            unit = f" {tc.unit}" if value is not None and tc.unit not in ("", "1") else ""
            self._emit("TC_ACCEPTED", {"sequence": seq, "command": command, "value": shown, "unit": unit})
        self.last = result
        return result
