"""A reach's trajectory stored compactly: a few kilobytes of binary, not a JSON text.

A trajectory is a mapping of names to sample series (``t``: s; ``hand``,
``shoulder_position``: m, one triple a sample; ``shoulder``, ``elbow``: rad). Each series is
stored as whole micro-units (1e-6 m, rad or s: far finer than any tracker), each component
as the difference from its previous sample, little-endian int16 (int32 or int64 when a
difference needs it), the whole zlib-compressed behind a header naming the series and their shapes:

    b"T1" · zlib(header length: uint32 · header: JSON [[name, [n, k…], dtype], …] · data)

A series read back is the decimal number of micro-units it was stored as (the float nearest
to it), so every value is within 5e-7 of the one sent and prints as few digits as it has.
Anything else (values that are not numbers, ragged series, beyond ±9e9) is kept as compressed
JSON, ``b"J1" · zlib(JSON)``, and read back as it was given.
"""

import json
import struct
import zlib
from itertools import chain
from typing import Any

import numpy as np

PACKED, AS_JSON = b"T1", b"J1"
MICRO = 1_000_000
"""Stored units per unit (m, rad, s)."""
_LIMIT = 9e9
"""Largest magnitude stored in micro-units (its micro-units stay exact in a double)."""
_LEVEL = 1
_WIDTHS = (("<i2", 16), ("<i4", 32), ("<i8", 64))
_NUMBERS = {int, float}
_ROWS = {list, tuple}
"""A sample of several components (a tuple as a validated request gives it)."""
"""zlib's fastest level: the integers' differences compress about as well at any level."""


def pack(trajectory: dict[str, Any] | None) -> bytes | None:
    """The stored form of a trajectory (None stays None)."""
    if trajectory is None:
        return None
    series = _series(trajectory)
    if series is None:
        text = json.dumps(trajectory, allow_nan=False, separators=(",", ":"))
        return AS_JSON + zlib.compress(text.encode(), _LEVEL)
    header, chunks = [], []
    for name, values in series.items():
        micro = np.rint(values * MICRO).astype(np.int64)
        steps = np.diff(micro, axis=0, prepend=np.zeros_like(micro[:1])).T  # component-major
        dtype = _narrowest(steps)
        header.append([name, list(values.shape), dtype])
        chunks.append(np.ascontiguousarray(steps, dtype=dtype).tobytes())
    head = json.dumps(header, separators=(",", ":")).encode()
    return PACKED + zlib.compress(struct.pack("<I", len(head)) + head + b"".join(chunks), _LEVEL)


def _narrowest(steps: np.ndarray) -> str:
    largest = int(np.abs(steps).max()) if steps.size else 0
    return next(dtype for dtype, bits in _WIDTHS if largest < 2 ** (bits - 1))


def unpack(blob: bytes | None) -> dict[str, Any] | None:
    """The trajectory a stored form holds (None stays None)."""
    if blob is None:
        return None
    kind, body = bytes(blob[:2]), zlib.decompress(blob[2:])
    if kind == AS_JSON:
        return json.loads(body)
    if kind != PACKED:
        raise ValueError(f"not a stored trajectory: it starts with {kind!r}")
    (length,) = struct.unpack_from("<I", body)
    at = 4 + length
    trajectory = {}
    for name, shape, dtype in json.loads(body[4:at]):
        count = int(np.prod(shape))
        steps = np.frombuffer(body, dtype=dtype, count=count, offset=at)
        at += steps.nbytes
        micro = np.cumsum(steps.reshape(shape[::-1]).T, axis=0, dtype=np.int64)
        trajectory[name] = (micro / MICRO).tolist()
    return trajectory


def _series(trajectory: dict[str, Any]) -> dict[str, np.ndarray] | None:
    """Each value as a float array of one sample a row; None unless all of them are."""
    if not isinstance(trajectory, dict):
        return None
    series = {}
    for name, values in trajectory.items():
        array = _floats(values)
        if array is None or not np.all(np.abs(array) <= _LIMIT):
            return None
        series[name] = array
    return series


def _floats(values: Any) -> np.ndarray | None:
    """A list of numbers, or of equally long lists (or tuples) of numbers, as floats (else
    None: text, booleans, None, ragged, deeper)."""
    if not isinstance(values, list | tuple):
        return None
    rows = values and type(values[0]) in _ROWS
    if rows:
        if not set(map(type, values)) <= _ROWS or len(widths := set(map(len, values))) != 1:
            return None
        flat = list(chain.from_iterable(values))
    else:
        flat = values
    if not set(map(type, flat)) <= _NUMBERS:
        return None
    array = np.array(flat, dtype=float)
    return array.reshape(len(values), widths.pop()) if rows else array
