"""The telemetry wire format, version 2: batches of per-cycle samples, status and event JSON.

Pure (no zenoh): the publisher encodes with it, every subscriber decodes with it, and
docs/telemetry.md describes the same bytes for decoders in other languages.

A telemetry message is a 12-byte little-endian header followed by `sample_count` rows of 136
bytes each, no padding::

    header  magic b"VFCT" | version u16 | sample_count u16 | dropped_before u32
    row     t f64 | cycle u32 | q1 .. tau2 14 x f64 | lateness f32 | drive_word1 u32
            | drive_word2 u32

`drive_word` is each drive's state word in its protocol's terms (CiA 402: the statusword; an
ODrive: its axis error), the protocol named in the status. Version 1 had CiA 402 statuswords
(u16) there, 132-byte rows: it is still decoded, its statuswords as drive words.

A new field, or any change of a field's type or meaning, is a new version; a decoder rejects
versions it does not know rather than guessing.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import starmap
from typing import Any

import numpy as np
import numpy.typing as npt

MAGIC = b"VFCT"
VERSION = 2
KNOWN_VERSIONS: tuple[int, ...] = (1, VERSION)

# Fields of one sample, in wire order, with their struct codes (all little-endian).
_COMMON_CODES: tuple[tuple[str, str], ...] = (
    ("t", "d"), ("cycle", "I"),
    ("q1", "d"), ("q2", "d"), ("qd1", "d"), ("qd2", "d"),
    ("x1", "d"), ("x2", "d"), ("xd1", "d"), ("xd2", "d"),
    ("v1", "d"), ("v2", "d"), ("e_c", "d"), ("speed", "d"),
    ("tau1", "d"), ("tau2", "d"),
    ("lateness", "f"),
)  # fmt: skip
_FIELD_CODES = (*_COMMON_CODES, ("drive_word1", "I"), ("drive_word2", "I"))
_V1_CODES = (*_COMMON_CODES, ("statusword1", "H"), ("statusword2", "H"))
V1_WORDS = {"statusword1": "drive_word1", "statusword2": "drive_word2"}
SAMPLE_FIELDS: tuple[str, ...] = tuple(name for name, _ in _FIELD_CODES)
FIELD_INDEX: dict[str, int] = {name: i for i, name in enumerate(SAMPLE_FIELDS)}

HEADER_STRUCT = struct.Struct("<4sHHI")  # magic, version, sample_count, dropped_before
SAMPLE_STRUCT = struct.Struct("<" + "".join(code for _, code in _FIELD_CODES))
HEADER_SIZE = HEADER_STRUCT.size  # 12
SAMPLE_SIZE = SAMPLE_STRUCT.size  # 136
MAX_SAMPLES = 0xFFFF  # sample_count is a u16
MAX_DROPPED = 0xFFFFFFFF  # dropped_before is a u32 and saturates there

# Byte offset of each field in a row.
FIELD_OFFSETS: dict[str, int] = {
    name: struct.calcsize("<" + "".join(code for _, code in _FIELD_CODES[:i]))
    for i, (name, _) in enumerate(_FIELD_CODES)
}
_NUMPY_CODES = {"d": "f8", "I": "u4", "f": "f4", "H": "u2"}


def _row_dtype(codes: Sequence[tuple[str, str]]) -> np.dtype[Any]:
    """The row as a packed numpy record, its offsets the wire offsets."""
    return np.dtype([(name, "<" + _NUMPY_CODES[code]) for name, code in codes])


ROW_DTYPE = _row_dtype(_FIELD_CODES)
ROW_DTYPES = {1: _row_dtype(_V1_CODES), VERSION: ROW_DTYPE}
_NATIVE = {name: np.dtype("=" + _NUMPY_CODES[code]) for name, code in _FIELD_CODES}
assert ROW_DTYPE.itemsize == SAMPLE_SIZE

SampleRow = tuple[float | int, ...]  # one sample, the values of SAMPLE_FIELDS in order

STATUS_SCHEMA = "vfc-hil/status/1"
EVENT_SCHEMA = "vfc-hil/event/1"
EVENT_HISTORY_SCHEMA = "vfc-hil/event-history/1"  # the reply to a get on the events key
# Keys of a status object after "schema", in order.
STATUS_FIELDS: tuple[str, ...] = (
    "state", "controller", "cycle", "t", "e_c", "speed", "tau", "lateness_us",
    "deadline_misses", "drives", "published", "dropped", "events_dropped",
)  # fmt: skip
EVENT_KINDS: tuple[str, ...] = ("state", "fault", "stop")


class SchemaError(ValueError):
    """Bytes that are not a message of a known version; the message is one line."""


@dataclass(frozen=True)
class Batch:
    """A decoded telemetry message: `rows` maps each of SAMPLE_FIELDS to a 1-D array.

    Arrays are native-endian copies: float64 for the SI values, uint32 `cycle`, float32
    `lateness` (s), uint32 drive words (a version 1 message's statuswords among them).
    """

    version: int
    dropped_before: int
    rows: dict[str, npt.NDArray[Any]]

    def __len__(self) -> int:
        return int(self.rows["t"].shape[0])


def encode_batch(rows: Sequence[SampleRow], dropped_before: int = 0) -> bytes:
    """One telemetry message: header, then one packed row per sample (tuples in field order).

    `dropped_before` counts the samples the publisher dropped since the previous message it
    sent; it saturates at 2**32 - 1.
    """
    n = len(rows)
    if n > MAX_SAMPLES:
        raise SchemaError(f"a telemetry message holds at most {MAX_SAMPLES} samples, got {n}")
    if dropped_before < 0:
        raise SchemaError(f"dropped_before must be >= 0, got {dropped_before}")
    try:
        body = b"".join(starmap(SAMPLE_STRUCT.pack, rows))
    except (struct.error, TypeError) as exc:
        raise SchemaError(_bad_row(rows, exc)) from None
    dropped = dropped_before if dropped_before < MAX_DROPPED else MAX_DROPPED
    return HEADER_STRUCT.pack(MAGIC, VERSION, n, dropped) + body


def _bad_row(rows: Sequence[SampleRow], exc: Exception) -> str:
    for i, row in enumerate(rows):
        try:
            SAMPLE_STRUCT.pack(*row)
        except (struct.error, TypeError) as err:
            got = len(row) if isinstance(row, tuple) else type(row).__name__
            return f"sample {i} is not {len(SAMPLE_FIELDS)} values in field order ({got}): {err}"
    return f"cannot encode samples: {exc}"


def decode_batch(data: bytes | bytearray | memoryview) -> Batch:
    """The samples of one telemetry message; SchemaError for anything but a known version."""
    size = len(data)
    if size < HEADER_SIZE:
        raise SchemaError(
            f"telemetry message of {size} bytes is shorter than its {HEADER_SIZE}-byte header"
        )
    magic, version, count, dropped = HEADER_STRUCT.unpack_from(data, 0)
    if magic != MAGIC:
        raise SchemaError(f"not a vfc-hil telemetry message: magic {magic!r}, expected {MAGIC!r}")
    if version not in KNOWN_VERSIONS:
        known = ", ".join(str(v) for v in KNOWN_VERSIONS)
        raise SchemaError(f"telemetry version {version} is unknown to this decoder (knows {known})")
    dtype = ROW_DTYPES[version]
    expected = HEADER_SIZE + count * dtype.itemsize
    if size != expected:
        raise SchemaError(
            f"telemetry v{version} message of {size} bytes, expected {expected} "
            f"({HEADER_SIZE} + {count} samples x {dtype.itemsize})"
        )
    table = np.frombuffer(data, dtype=dtype, count=count, offset=HEADER_SIZE)
    names = {V1_WORDS.get(name, name): name for name in dtype.names or ()}
    rows = {name: table[names[name]].astype(_NATIVE[name]) for name in SAMPLE_FIELDS}
    return Batch(version=version, dropped_before=int(dropped), rows=rows)


# --- status and events: JSON objects, UTF-8 -----------------------------------------------
def _finite(obj: Any) -> Any:
    """JSON has no NaN or infinity: they are written as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def encode_json(obj: Mapping[str, Any]) -> bytes:
    """Compact UTF-8 JSON; non-finite floats become null (JSON has no NaN)."""
    try:
        text = json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    except ValueError:
        text = json.dumps(_finite(obj), separators=(",", ":"), ensure_ascii=False)
    return text.encode("utf-8")


def decode_json(data: bytes | bytearray | memoryview, schema: str | None = None) -> dict[str, Any]:
    """A status or event object; with `schema`, its "schema" must be exactly that."""
    try:
        obj = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise SchemaError(f"not a UTF-8 JSON message: {exc}") from None
    if not isinstance(obj, dict):
        raise SchemaError(f"expected a JSON object, got {type(obj).__name__}")
    got = obj.get("schema")
    if not isinstance(got, str):
        raise SchemaError('JSON message without a "schema" string')
    if schema is not None and got != schema:
        raise SchemaError(f"schema {got!r} is unknown here (expected {schema!r})")
    return obj


def event_message(
    kind: str,
    message: str,
    t: float | None = None,
    cycle: int | None = None,
    seq: int | None = None,
    run: str | None = None,
) -> dict[str, Any]:
    """An event object, with its number in the run when it has one (`seq`, from 0: what lets a
    subscriber that came late tell the history's events from the live ones) and the service
    that said it (`run`: a subscriber cannot tell from the order of two key expressions whether
    an event came before its service's token went); ValueError for a kind not in EVENT_KINDS."""
    if kind not in EVENT_KINDS:
        raise ValueError(f"event kind {kind!r} is not one of {', '.join(EVENT_KINDS)}")
    ev = {"schema": EVENT_SCHEMA, "kind": kind, "t": t, "cycle": cycle, "message": message}
    if seq is not None:
        ev["seq"] = seq
    if run is not None:
        ev["run"] = run
    return ev


def event_run(ev: Mapping[str, Any]) -> str | None:
    """The run an event says it is of (`run`); None when it says none (an older service)."""
    run = ev.get("run")
    return run if isinstance(run, str) else None


def event_history_message(events: list[dict[str, Any]]) -> dict[str, Any]:
    """The reply to a get on the events key: the events the service kept, in order."""
    return {"schema": EVENT_HISTORY_SCHEMA, "events": events}
