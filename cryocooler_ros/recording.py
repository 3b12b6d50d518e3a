"""Recording of a run: every topic to MCAP (raw CDR, ``ros2msg`` schemas as rosbag2 writes them, opens in Foxglove)
and the main channels to CSV.

No rclpy here: the recorder node subscribes with ``raw=True`` and hands the CDR bytes to :class:`McapRecorder`.
Each channel carries a sequence number so that a lost message shows as a gap (:func:`mcap_summary`).
"""

from __future__ import annotations

import csv
import math
import os
import re
import struct
import sys
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from .errors import ConfigError, RangeError

__all__ = [
    "CsvChannels",
    "McapRecorder",
    "mcap_summary",
    "message_definition",
    "read_csv_channels",
    "read_mcap",
]

#: Separator between the definitions of a ``ros2msg`` schema (as rosbag2 and Foxglove write it).
DEFINITION_SEPARATOR = "=" * 80

_BUILTIN_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring", "time", "duration",  # time/duration: ROS 1 builtins mcap_ros2 still accepts
})
_ARRAY_SUFFIX = re.compile(r"\[[^\]]*\]$")  # [], [3], [<=5]
_STRING_BOUND = re.compile(r"^(w?string)<=\d+$")  # string<=10
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


# ---------------------------------------------------------------------------------------------------- schemas
def _split_type(type_name: str) -> tuple[str, str]:
    """``"pkg/msg/Type"`` or ``"pkg/Type"`` -> ``("pkg", "Type")``."""
    m = _TYPE_NAME.match(type_name.strip())
    if not m:
        raise RangeError(f"message type {type_name!r}: expected 'pkg/msg/Type' or 'pkg/Type'")
    return m.group(1), m.group(2)


def _msg_dirs(pkg: str) -> list[Path]:
    """Directories that may hold ``<pkg>``'s ``.msg`` files: the ament index first, then ``sys.prefix/share``."""
    dirs: list[Path] = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

            try:
                dirs.append(Path(get_package_share_directory(pkg)) / "msg")
            except (PackageNotFoundError, ValueError, OSError):
                pass
        except ImportError:
            pass
    dirs.append(Path(sys.prefix) / "share" / pkg / "msg")
    return dirs


def _msg_text(pkg: str, name: str) -> str:
    for d in _msg_dirs(pkg):
        f = d / f"{name}.msg"
        if f.is_file():
            return f.read_text(encoding="utf-8")
    looked = ", ".join(str(d) for d in _msg_dirs(pkg))
    raise ConfigError(f"message definition {pkg}/msg/{name}.msg not found (looked in {looked})")


def _dependencies(pkg: str, text: str) -> list[str]:
    """Non-builtin field types of a ``.msg`` text, as ``"pkg/Type"``, in order of first use."""
    deps: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        base = _ARRAY_SUFFIX.sub("", line.split()[0])  # the type is the first token, also of "int32 X=1"
        bounded = _STRING_BOUND.match(base)
        if bounded:
            base = bounded.group(1)
        if base in _BUILTIN_TYPES:
            continue
        if base == "Header":
            dep = "std_msgs/Header"
        elif "/" in base:
            dpkg, dname = _split_type(base)
            dep = f"{dpkg}/{dname}"
        else:
            dep = f"{pkg}/{base}"
        if dep not in deps:
            deps.append(dep)
    return deps


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a message type, concatenated as rosbag2 does.

    The type's own ``.msg`` text, then every nested type once (depth first, in order of use) as
    ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text``.

    Parameters
    ----------
    type_name : str
        ``"pkg/msg/Type"`` (e.g. ``"diagnostic_msgs/msg/DiagnosticStatus"``) or ``"pkg/Type"``.

    Raises
    ------
    RangeError
        Malformed type name.
    ConfigError
        A ``.msg`` file cannot be found.
    """
    pkg, name = _split_type(type_name)
    seen = {f"{pkg}/{name}"}

    def expand(p: str, n: str) -> str:
        text = _msg_text(p, n)
        out = text
        for dep in _dependencies(p, text):
            if dep in seen:
                continue
            seen.add(dep)
            dp, dn = dep.split("/")
            out += f"\n{DEFINITION_SEPARATOR}\nMSG: {dep}\n" + expand(dp, dn)
        return out

    return expand(pkg, name)


# ---------------------------------------------------------------------------------------------------- MCAP
#: A Message record's head: opcode, record length, channel id, sequence, log time, publish time (then the data).
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_OPCODE = 0x05
_MESSAGE_INDEX_OPCODE = 0x07


class _ChunkedWriter:
    """An MCAP writer with a fast message path: the file :class:`mcap.writer.Writer` writes with its defaults
    (ZSTD chunks of ``chunk_size`` bytes, every index, statistics, summary offsets, CRCs of chunks and summary),
    byte for byte.

    A message costs one precompiled ``struct`` pack into the chunk buffer and an entry in the chunk's message
    index; every other record is mcap's own (:mod:`mcap.records`). The statistics are derived from the message
    indexes when a chunk is closed. ``test_recording_mcap.py`` compares the output with ``Writer``'s.
    """

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._schemas: list[Any] = []
        self._channels: list[Any] = []
        self._chunk = bytearray()
        #: The open chunk's message index: channel id -> [log_time, offset, log_time, offset, ...].
        self._index: dict[int, list[int]] = {}
        self._chunk_indexes: list[Any] = []
        self._counts: dict[int, int] = {}  # channel id -> messages, in order of each channel's first message
        self._start_time = 0
        self._end_time = 0

    @property
    def message_count(self) -> int:
        return sum(self._counts.values()) + sum(len(e) for e in self._index.values()) // 2

    def start(self, profile: str, library: str) -> None:
        from mcap.records import Header
        from mcap.writer import MCAP0_MAGIC

        self._stream.write(MCAP0_MAGIC + _records(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        from mcap.records import Schema

        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._add_to_chunk(_records(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        from mcap.records import Channel

        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, metadata={},
                          schema_id=schema_id)
        self._channels.append(channel)
        self._add_to_chunk(_records(channel))
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        """Append a Message record to the open chunk (no argument checks)."""
        head = _MESSAGE_HEAD.pack(_MESSAGE_OPCODE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        chunk = self._chunk
        entries = self._index.get(channel_id)
        if entries is None:
            entries = self._index[channel_id] = []
        entries += (log_time, len(chunk))
        chunk += head
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def finish(self) -> None:
        """Close the open chunk, write the summary and the footer (the stream stays open)."""
        from mcap.opcode import Opcode
        from mcap.records import DataEnd, Footer, Statistics, SummaryOffset
        from mcap.writer import MCAP0_MAGIC

        self._finish_chunk()
        out = self._stream
        out.write(_records(DataEnd(data_section_crc=0)))
        summary_start = out.tell()
        statistics = Statistics(
            attachment_count=0, channel_count=len(self._channels), channel_message_counts=self._counts,
            chunk_count=len(self._chunk_indexes), message_count=sum(self._counts.values()),
            message_end_time=self._end_time, message_start_time=self._start_time, metadata_count=0,
            schema_count=len(self._schemas))
        groups = ((Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels), (Opcode.STATISTICS, [statistics]),
                  (Opcode.CHUNK_INDEX, self._chunk_indexes), (Opcode.ATTACHMENT_INDEX, []),
                  (Opcode.METADATA_INDEX, []))
        summary = bytearray()
        offsets = []
        for opcode, records in groups:
            start = len(summary)
            summary += _records(*records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=len(summary) - start))
        offset_start = summary_start + len(summary)
        summary += _records(*offsets)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), zlib.crc32(summary))
        out.write(summary)
        out.write(_records(Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc)))
        out.write(MCAP0_MAGIC)

    def _add_to_chunk(self, record: bytes) -> None:
        self._chunk += record
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes."""
        import zstandard
        from mcap.records import Chunk, ChunkIndex

        if not self._index:
            return
        data = bytes(self._chunk)
        start = min(min(e[0::2]) for e in self._index.values())
        end = max(max(e[0::2]) for e in self._index.values())
        compressed = zstandard.compress(data)
        out = self._stream
        chunk_start = out.tell()
        record = _records(Chunk(compression="zstd", data=compressed, message_end_time=end, message_start_time=start,
                                uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data)))
        out.write(record)
        offsets: dict[int, int] = {}
        pos = index_start = out.tell()
        counts = self._counts
        for channel_id, entries in self._index.items():
            n = len(entries)
            index = struct.pack(f"<BQHI{n}Q", _MESSAGE_INDEX_OPCODE, 6 + 8 * n, channel_id, 8 * n, *entries)
            out.write(index)
            offsets[channel_id] = pos
            pos += len(index)
            counts[channel_id] = counts.get(channel_id, 0) + n // 2
        self._start_time = start if not self._chunk_indexes else min(start, self._start_time)
        self._end_time = max(end, self._end_time)
        self._chunk_indexes.append(ChunkIndex(
            chunk_length=len(record), chunk_start_offset=chunk_start, compression="zstd",
            compressed_size=len(compressed), message_end_time=end, message_index_length=pos - index_start,
            message_index_offsets=offsets, message_start_time=start, uncompressed_size=len(data)))
        self._chunk = bytearray()
        self._index = {}


def _records(*records: Any) -> bytes:
    """The bytes of mcap records (:mod:`mcap.records`)."""
    from mcap.data_stream import RecordBuilder

    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    return builder.end()


class McapRecorder:
    """Write raw CDR messages to an MCAP file (profile ``ros2``, schema ``ros2msg``, encoding ``cdr``).

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created.

    Examples
    --------
    >>> with McapRecorder("run.mcap") as rec:                       # doctest: +SKIP
    ...     rec.add_topic("/cryocooler/cmd/current_a", "std_msgs/msg/Float64")
    ...     rec.write("/cryocooler/cmd/current_a", cdr_bytes, log_time_ns=10**9)
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: IO[bytes] | None = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = _ChunkedWriter(self._stream)
        self._writer.start(profile="ros2", library="cryocooler_ros")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._next_seq: dict[str, int] = {}

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type of every added topic."""
        return dict(self._types)

    def add_topic(self, topic: str, type_name: str) -> None:
        """Register a channel for ``topic`` with message type ``type_name`` (``"pkg/msg/Type"``).

        Adding the same topic with the same type again does nothing; with another type it is an error.
        """
        self._check_open()
        if topic in self._types:
            if self._types[topic] != type_name:
                raise RangeError(f"topic {topic!r} already recorded as {self._types[topic]}, not {type_name}")
            return
        pkg, name = _split_type(type_name)
        schema_name = f"{pkg}/msg/{name}"
        if schema_name not in self._schemas:
            data = message_definition(schema_name).encode()
            self._schemas[schema_name] = self._writer.register_schema(name=schema_name, encoding="ros2msg", data=data)
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[schema_name])
        self._types[topic] = type_name
        self._next_seq[topic] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int | None = None) -> None:
        """Append one message.

        Parameters
        ----------
        topic : str
            A topic registered with :meth:`add_topic`.
        data : bytes
            The message's CDR serialisation (as received with ``raw=True``), written unchanged.
        log_time_ns : int
            Receive time (ns; simulated time in lock-step runs).
        publish_time_ns : int, optional
            Source time (ns); default ``log_time_ns``.
        sequence : int, optional
            The publisher's sequence number, if known (a loss upstream then shows as a gap); default: this
            channel's running count (0, 1, 2, ...).
        """
        self._check_open()
        if topic not in self._channels:
            raise RangeError(f"topic {topic!r} not added to the recording (known: {sorted(self._channels)})")
        if isinstance(log_time_ns, bool) or not isinstance(log_time_ns, (int, np.integer)) or log_time_ns < 0:
            raise RangeError(f"log_time_ns: {log_time_ns!r} must be an integer >= 0")
        pub = int(log_time_ns) if publish_time_ns is None else int(publish_time_ns)
        seq = self._next_seq[topic] if sequence is None else int(sequence)
        if not 0 <= seq < 2**32:
            raise RangeError(f"sequence: {seq} must be in [0, 2**32)")
        self._writer.add_message(channel_id=self._channels[topic], log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=pub, sequence=seq)
        self._next_seq[topic] = seq + 1

    def appender(self, topic: str) -> Callable[[bytes, int], None]:
        """:meth:`write` for ``topic`` without argument checks, as ``append(data, log_time_ns)``: publish time
        ``log_time_ns``, the channel's running sequence. For a recorder's per-message path: ``data`` must be
        bytes and ``log_time_ns`` an int >= 0."""
        self._check_open()
        if topic not in self._channels:
            raise RangeError(f"topic {topic!r} not added to the recording (known: {sorted(self._channels)})")
        channel_id, next_seq, add = self._channels[topic], self._next_seq, self._writer.add_message

        def append(data: bytes, log_time_ns: int) -> None:
            if self._stream is None:
                raise RangeError(f"recording {self.path} is closed")
            seq = next_seq[topic]
            add(channel_id, log_time_ns, data, log_time_ns, seq)
            next_seq[topic] = seq + 1

        return append

    def close(self) -> None:
        """Finish the file (summary, index); idempotent."""
        if self._stream is None:
            return
        try:
            self._writer.finish()
        finally:
            self._stream.close()
            self._stream = None

    def _check_open(self) -> None:
        if self._stream is None:
            raise RangeError(f"recording {self.path} is closed")

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def read_mcap(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Decode every message of an MCAP file (``mcap_ros2``'s dynamic CDR decoder).

    Returns
    -------
    dict
        Topic -> ``[(log_time_ns, message), ...]`` in log-time order; messages are ``SimpleNamespace``-like with
        the ROS field names. Every channel appears, also one without messages.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    wanted = None if topics is None else set(topics)
    out: dict[str, list[tuple[int, Any]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is not None:
            for ch in summary.channels.values():
                if wanted is None or ch.topic in wanted:
                    out.setdefault(ch.topic, [])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(topics=wanted, log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def mcap_summary(path: str | Path) -> dict[str, Any]:
    """Topics, message counts and sequence gaps of an MCAP file, without decoding payloads.

    Returns
    -------
    dict
        ``{"message_count": int, "start_ns": int | None, "end_ns": int | None, "topics": {topic: {"type": str,
        "message_count": int, "first_sequence", "last_sequence", "missing": int (messages absent between first
        and last sequence), "gaps": [[last_seen, next_seen], ...], "out_of_order": int}}}``. JSON-serialisable.
    """
    from mcap.reader import make_reader

    seqs: dict[int, list[int]] = {}
    times: list[int] = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = dict(summary.channels) if summary is not None else {}
        schemas = dict(summary.schemas) if summary is not None else {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            channels.setdefault(channel.id, channel)
            if schema is not None:
                schemas.setdefault(schema.id, schema)
            seqs.setdefault(channel.id, []).append(message.sequence)
            times.append(message.log_time)
    topics: dict[str, Any] = {}
    for cid, ch in sorted(channels.items()):
        s = np.asarray(seqs.get(cid, []), dtype=np.int64)
        d = np.diff(s)
        gap_idx = np.flatnonzero(d > 1)
        schema = schemas.get(ch.schema_id)
        topics[ch.topic] = {
            "type": schema.name if schema is not None else "",
            "message_count": int(s.size),
            "first_sequence": int(s[0]) if s.size else None,
            "last_sequence": int(s[-1]) if s.size else None,
            "missing": int(np.sum(d[gap_idx] - 1)),
            "gaps": [[int(s[i]), int(s[i + 1])] for i in gap_idx],
            "out_of_order": int(np.count_nonzero(d < 1)),
        }
    return {
        "message_count": len(times),
        "start_ns": min(times) if times else None,
        "end_ns": max(times) if times else None,
        "topics": topics,
    }


# ---------------------------------------------------------------------------------------------------- CSV
class CsvChannels:
    """The main channels of a run as a CSV file: one header row, one row per sample.

    Floats are written with ``repr`` (exact round trip), booleans as 1/0, missing values as empty cells (read
    back as NaN).

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created.
    columns : list of str
        Column names, in order (e.g. ``["seq", "time_s", "cold_tip_k", ...]``).
    """

    def __init__(self, path: str | Path, columns: list[str]) -> None:
        cols = list(columns)
        if not cols or len(set(cols)) != len(cols) or not all(isinstance(c, str) and c for c in cols):
            raise RangeError(f"columns: {cols!r} must be a non-empty list of distinct non-empty names")
        self.path = Path(path)
        self.columns = cols
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[str] | None = open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.writer(self._file)
        self._csv.writerow(cols)
        self.row_count = 0
        self._text_cells: dict[str, str] = {}  # value text -> cell (write_texts)

    def write_row(self, row: Mapping[str, Any]) -> None:
        """Append one row; keys must be column names (missing ones are left empty)."""
        if self._file is None:
            raise RangeError(f"CSV {self.path} is closed")
        unknown = set(row) - set(self.columns)
        if unknown:
            raise RangeError(f"unknown CSV column(s) {sorted(unknown)} (columns: {self.columns})")
        self._csv.writerow([_cell(row.get(c)) for c in self.columns])
        self.row_count += 1

    def write_texts(self, texts: Mapping[str, str], keys: Sequence[str] | None = None) -> None:
        """Append one row from a state's value texts (``DiagnosticStatus`` items): the row :meth:`write_row`
        writes for the values ``parse_state`` makes of them (true/false as 1/0, a number as its float, other text
        as is), without parsing each value again (a text's cell is remembered).

        ``keys``: the item key of each column (default: the column names); a missing item is an empty cell.
        """
        if self._file is None:
            raise RangeError(f"CSV {self.path} is closed")
        cells = self._text_cells
        row = [texts.get(k, "") for k in (keys or self.columns)]
        self._csv.writerow([cells[t] if t in cells else self._text_cell(t) for t in row])
        self.row_count += 1

    def _text_cell(self, text: str) -> str:
        if len(self._text_cells) >= _TEXT_CELLS_MAX:
            self._text_cells.clear()
        cell = self._text_cells[text] = _cell(_parse_text(text))
        return cell

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        """Close the file; idempotent."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> CsvChannels:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


#: write_texts remembers this many value texts' cells at most (then starts again).
_TEXT_CELLS_MAX = 4096


def _parse_text(text: str) -> bool | float | str:
    """A value text as ``nodes.common.parse_items`` reads it: true/false as bool, a number as float, else str."""
    if text == "true" or text == "false":
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return "nan" if math.isnan(v) else repr(v)
    return str(value)


def read_csv_channels(path: str | Path) -> dict[str, np.ndarray]:
    """Read a :class:`CsvChannels` file: column -> array (float if every cell is numeric or empty, else str)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ConfigError(f"{path}: empty CSV file (no header row)")
    header, body = rows[0], rows[1:]
    for n, r in enumerate(body, start=2):
        if len(r) != len(header):
            raise ConfigError(f"{path}:{n}: {len(r)} cells, header has {len(header)}")
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        cells = [r[j] for r in body]
        try:
            out[name] = np.array([float(c) if c != "" else math.nan for c in cells], dtype=float)
        except ValueError:
            out[name] = np.array(cells, dtype=str)
    return out
