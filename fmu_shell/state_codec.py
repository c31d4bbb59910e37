"""The byte format of a Python-backed unit's FMU state: numbers and containers, never code.

``fmi2SerializeFMUstate`` / ``fmi3SerializeFMUState`` of our binary hand the unit's state (what
its ``_get_fmu_state`` returns) to :func:`encode`; deserializing hands the bytes to
:func:`decode`, then :func:`conform` holds the decoded tree against a state the same instance
takes at that moment, so that everything the unit restores has the shape it expects. Nothing in
a state can name a class, a function or a module: a crafted state can be refused, never run.

Format (version :data:`FORMAT_VERSION`, little-endian)::

    b"QCST"  u16 version  value

    value := b"N"                          None
           | b"T" | b"F"                   True, False
           | b"i" i64                      int (-2^63 .. 2^63 - 1)
           | b"d" f64                      float (every bit: NaN payloads, signed zeros)
           | b"s" u32 n, n bytes UTF-8     str
           | b"b" u32 n, n bytes           bytes
           | b"l" u32 n, n values          list
           | b"t" u32 n, n values          tuple
           | b"m" u32 n, n (str value)     dict with str keys, in order
           | b"a" u8 dtype, u8 ndim, ndim u32 dims, the elements (C order)
                                           numpy array of float64, int64, int32, uint8 or bool

Every count and length is checked against the bytes left before anything is allocated, the
nesting is at most :data:`MAX_DEPTH` deep, and the value must end exactly where the bytes do:
:func:`decode` allocates at most about as much as it is given, whatever the bytes say.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

MAGIC = b"QCST"
FORMAT_VERSION = 1
#: containers nest at most this deep (a unit's state is a few levels deep)
MAX_DEPTH = 16
#: array element types: code -> numpy dtype (little-endian)
DTYPES = {1: np.dtype("<f8"), 2: np.dtype("<i8"), 3: np.dtype("<i4"), 4: np.dtype("u1"),
          5: np.dtype("?")}
_CODES = {dt: code for code, dt in DTYPES.items()}
#: arrays have at most this many dimensions
MAX_NDIM = 4

_HEAD = struct.Struct("<4sH")
_U32 = struct.Struct("<I")
_I64 = struct.Struct("<q")
_F64 = struct.Struct("<d")


class StateFormatError(ValueError):
    """Bytes that are not a state of this format, or a state of the wrong shape."""


# -------------------------------------------------------------------------------- encode
def encode(value: Any) -> bytes:
    """``value`` (None, bool, int, float, str, bytes, list, tuple, dict with str keys, numpy
    arrays and numpy scalars of the types above) as bytes; anything else is a
    :class:`StateFormatError` naming where it sits."""
    out = bytearray(_HEAD.pack(MAGIC, FORMAT_VERSION))
    _encode(value, out, "state", 0)
    return bytes(out)


def _encode(v: Any, out: bytearray, where: str, depth: int) -> None:
    if depth > MAX_DEPTH:
        raise StateFormatError(f"{where}: nested deeper than {MAX_DEPTH} levels")
    if v is None:
        out += b"N"
    elif v is True or v is False or isinstance(v, np.bool_):
        out += b"T" if v else b"F"
    elif isinstance(v, int | np.integer):
        try:
            out += b"i" + _I64.pack(int(v))
        except struct.error:
            raise StateFormatError(f"{where} = {v}: an int beyond 64 bits") from None
    elif isinstance(v, float | np.floating):
        out += b"d" + _F64.pack(float(v))
    elif isinstance(v, str):
        data = v.encode("utf-8")
        out += b"s" + _U32.pack(len(data)) + data
    elif isinstance(v, bytes | bytearray):
        out += b"b" + _U32.pack(len(v)) + bytes(v)
    elif isinstance(v, list | tuple):
        out += (b"l" if isinstance(v, list) else b"t") + _U32.pack(len(v))
        for i, item in enumerate(v):
            _encode(item, out, f"{where}[{i}]", depth + 1)
    elif isinstance(v, dict):
        out += b"m" + _U32.pack(len(v))
        for key, item in v.items():
            if not isinstance(key, str):
                raise StateFormatError(f"{where}: key {key!r} is not a str")
            data = key.encode("utf-8")
            out += _U32.pack(len(data)) + data
            _encode(item, out, f"{where}[{key!r}]", depth + 1)
    elif isinstance(v, np.ndarray):
        dt = v.dtype.newbyteorder("<") if v.dtype.byteorder == ">" else v.dtype
        code = _CODES.get(np.dtype(dt.str.replace("=", "<")))
        if code is None or v.ndim > MAX_NDIM:
            raise StateFormatError(f"{where}: array of {v.dtype} with {v.ndim} dimensions "
                                   f"(expected one of float64, int64, int32, uint8, bool, at "
                                   f"most {MAX_NDIM} dimensions)")
        out += b"a" + bytes((code, v.ndim)) + b"".join(_U32.pack(n) for n in v.shape)
        out += np.ascontiguousarray(v, dtype=DTYPES[code]).tobytes()
    else:
        raise StateFormatError(f"{where}: a {type(v).__name__} cannot go into an FMU state "
                               "(numbers, strings, bytes, lists, tuples, dicts, arrays only)")


# -------------------------------------------------------------------------------- decode
def decode(data: bytes) -> Any:
    """The value :func:`encode` made ``data`` from; :class:`StateFormatError` for anything
    else (another format version is named with ours)."""
    data = bytes(data)
    if len(data) < _HEAD.size:
        raise StateFormatError(f"{len(data)} bytes: too short for a unit state")
    magic, version = _HEAD.unpack_from(data)
    if magic != MAGIC:
        raise StateFormatError("not a unit state of this format (no QCST header)")
    if version != FORMAT_VERSION:
        raise StateFormatError(f"unit state format version {version}; this FMU reads version "
                               f"{FORMAT_VERSION}")
    reader = _Reader(data, _HEAD.size)
    value = reader.value(0)
    if reader.pos != len(data):
        raise StateFormatError(f"{len(data) - reader.pos} bytes left over after the state")
    return value


class _Reader:
    def __init__(self, data: bytes, pos: int) -> None:
        self.data = data
        self.pos = pos

    def take(self, n: int) -> bytes:
        if n > len(self.data) - self.pos:
            raise StateFormatError(f"truncated: {n} bytes wanted at offset {self.pos}, "
                                   f"{len(self.data) - self.pos} left")
        chunk = self.data[self.pos:self.pos + n]
        self.pos += n
        return chunk

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def count(self, least_bytes_each: int) -> int:
        """A count of items that each take at least ``least_bytes_each`` bytes."""
        n = self.u32()
        if n * least_bytes_each > len(self.data) - self.pos:
            raise StateFormatError(f"a count of {n} at offset {self.pos - 4} exceeds the "
                                   f"{len(self.data) - self.pos} bytes left")
        return n

    def text(self) -> str:
        raw = self.take(self.count(1))
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise StateFormatError(f"a string before offset {self.pos} is not UTF-8") from None

    def value(self, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise StateFormatError(f"nested deeper than {MAX_DEPTH} levels")
        tag = self.take(1)
        if tag == b"N":
            return None
        if tag == b"T":
            return True
        if tag == b"F":
            return False
        if tag == b"i":
            return _I64.unpack(self.take(8))[0]
        if tag == b"d":
            return _F64.unpack(self.take(8))[0]
        if tag == b"s":
            return self.text()
        if tag == b"b":
            return self.take(self.count(1))
        if tag in (b"l", b"t"):
            items = [self.value(depth + 1) for _ in range(self.count(1))]
            return items if tag == b"l" else tuple(items)
        if tag == b"m":
            out = {}
            for _ in range(self.count(5)):
                key = self.text()
                if key in out:
                    raise StateFormatError(f"key {key!r} twice")
                out[key] = self.value(depth + 1)
            return out
        if tag == b"a":
            code, ndim = self.take(2)
            if code not in DTYPES or ndim > MAX_NDIM:
                raise StateFormatError(f"array of element code {code} with {ndim} dimensions "
                                       f"at offset {self.pos - 2}")
            shape = tuple(self.u32() for _ in range(ndim))
            dt = DTYPES[code]
            n = 1
            for d in shape:
                n *= d
            raw = self.take(n * dt.itemsize)
            arr = np.frombuffer(raw, dtype=dt).reshape(shape).copy()
            if dt == np.dtype("?") and arr.view(np.uint8).max(initial=0) > 1:
                raise StateFormatError("a bool array holds bytes other than 0 and 1")
            return arr.astype(dt.newbyteorder("="), copy=False)
        raise StateFormatError(f"unknown tag {tag!r} at offset {self.pos - 1}")


# -------------------------------------------------------------------------------- conform
def conform(value: Any, template: Any, where: str = "state") -> None:
    """Check that ``value`` (decoded from outside) has the structure of ``template`` (a state
    the unit made itself): the same container types, dict keys and lengths, arrays of the same
    shape and element type, numbers for numbers. ``None`` and a str may stand for each other
    (an optional message). :class:`StateFormatError` names the first place that differs."""
    if template is None or value is None:
        if not isinstance(value, str | type(None)) or not isinstance(template, str | type(None)):
            raise StateFormatError(f"{where}: {type(value).__name__} where the unit keeps "
                                   f"{type(template).__name__}")
        return
    if isinstance(template, np.ndarray):
        if (not isinstance(value, np.ndarray) or value.shape != template.shape
                or value.dtype != template.dtype):
            got = (f"array {value.dtype} {value.shape}" if isinstance(value, np.ndarray)
                   else type(value).__name__)
            raise StateFormatError(f"{where}: {got}, expected array {template.dtype} "
                                   f"{template.shape}")
        return
    if isinstance(template, bool | np.bool_):
        if not isinstance(value, bool):
            raise StateFormatError(f"{where}: {value!r}, expected a bool")
        return
    if isinstance(template, int | float | np.integer | np.floating):
        kind = int if isinstance(template, int | np.integer) else float
        if isinstance(value, bool) or not isinstance(value, kind):
            raise StateFormatError(f"{where}: {value!r}, expected a {kind.__name__}")
        return
    if isinstance(template, dict):
        if not isinstance(value, dict) or list(value) != list(template):
            keys = sorted(value) if isinstance(value, dict) else type(value).__name__
            raise StateFormatError(f"{where}: keys {keys}, expected {sorted(template)}")
        for key, item in template.items():
            conform(value[key], item, f"{where}[{key!r}]")
        return
    if isinstance(template, list | tuple):
        if type(value) is not type(template) or len(value) != len(template):
            raise StateFormatError(f"{where}: {type(value).__name__} of "
                                   f"{len(value) if hasattr(value, '__len__') else '?'}, "
                                   f"expected {type(template).__name__} of {len(template)}")
        for i, (a, b) in enumerate(zip(value, template, strict=True)):
            conform(a, b, f"{where}[{i}]")
        return
    if type(value) is not type(template):
        raise StateFormatError(f"{where}: {type(value).__name__}, expected "
                               f"{type(template).__name__}")
