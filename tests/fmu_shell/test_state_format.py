"""FMU states of our Python-backed units are numbers, never code (fmu_shell/state_codec.py).

* the codec round-trips every value a unit keeps, every bit of every float;
* it refuses truncated, oversized, nested-too-deep, malformed and pickled payloads without
  allocating more than about what it was given;
* through our FMU binary (the test unit QcStatusPy, and the plant and the Raibert controller in
  tests/fmu_shell/test_fmu_binary.py): a crafted state with a valid header before a pickle that
  would run a command is refused with fmi2Error and a log line, and runs nothing; so are states
  of another build, another format version, truncated and bit-flipped states; a genuine state
  still restores and continues bit-identically.
"""

from __future__ import annotations

import math
import os
import pickle
import random
import re
import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi2 import fmi2Error, fmi2OK
from fmus.fmi_slave import LoggedSlave, status
from quadcosim.fmu_shell.state_codec import (
    FORMAT_VERSION,
    MAX_DEPTH,
    StateFormatError,
    conform,
    decode,
    encode,
)

#: our binary's state header (fmu_shell/binary/instance.c): magic, format version, GUID,
#: machine state, terminated, last time, payload size
HEADER = struct.Struct("<4sI64siidQ")
STEP_COMPLETE = 4  # the binary's State enum: stepComplete


def sample_state() -> dict:
    return {"core": {"grid": (0.0, 12, 1e-3), "qt": np.linspace(-1, 1, 18),
                     "anchored": np.array([True, False, True, True]),
                     "ids": np.arange(6, dtype=np.int64).reshape(2, 3),
                     "small": np.array([1, 2], dtype=np.int32),
                     "raw": np.array([0, 255], dtype=np.uint8)},
            "values": {"q": np.array([math.nan, -0.0, math.inf, 5e-324])},
            "strings": {"label": "Grüße"}, "failed": None, "blob": b"\x00\x01",
            "legs": [(1.0, -2.0, 3.0)] * 4, "phase": 3, "big": -(2**63), "ok": True}


def same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
                and a.tobytes() == b.tobytes())
    if isinstance(a, float):
        return isinstance(b, float) and struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    return type(a) is type(b) and a == b


# ------------------------------------------------------------------------------- the codec
def test_round_trip_keeps_every_bit_and_every_type():
    state = sample_state()
    data = encode(state)
    assert data[:4] == b"QCST" and struct.unpack_from("<H", data, 4)[0] == FORMAT_VERSION
    back = decode(data)
    assert same(back, state)
    conform(back, state)
    nan_payload = struct.unpack("<d", bytes.fromhex("0100000000f87f7f"))[0]
    assert struct.pack("<d", decode(encode(nan_payload))) == struct.pack("<d", nan_payload)


def test_what_cannot_be_encoded_is_named():
    with pytest.raises(StateFormatError, match=r"state\['core'\]\['f'\]: a builtin_function"):
        encode({"core": {"f": len}})
    with pytest.raises(StateFormatError, match="an int beyond 64 bits"):
        encode([2**64])
    with pytest.raises(StateFormatError, match="array of complex128"):
        encode(np.zeros(2, complex))


def test_every_truncation_and_trailing_byte_is_refused():
    data = encode(sample_state())
    for n in range(len(data)):
        with pytest.raises(StateFormatError):
            decode(data[:n])
    with pytest.raises(StateFormatError, match="1 bytes left over"):
        decode(data + b"N")


@pytest.mark.parametrize(("payload", "message"), [
    (b"l" + struct.pack("<I", 0xFFFFFFFF), "a count of 4294967295"),
    (b"s" + struct.pack("<I", 1 << 31) + b"x", "a count of 2147483648"),
    (b"a\x01\x03" + struct.pack("<III", 1 << 16, 1 << 16, 1 << 16), "truncated: "),
    (b"a\x09\x01" + struct.pack("<I", 1), "element code 9"),
    (b"a\x01\x07", "7 dimensions"),
    (b"a\x05\x01" + struct.pack("<I", 1) + b"\x02", "bytes other than 0 and 1"),
    (b"s" + struct.pack("<I", 2) + b"\xff\xfe", "not UTF-8"),
    (b"m" + struct.pack("<I", 2) + (struct.pack("<I", 1) + b"kN") * 2, "key 'k' twice"),
    ((b"l" + struct.pack("<I", 1)) * (MAX_DEPTH + 2) + b"N", "nested deeper"),
    (b"X", "unknown tag b'X'"),
], ids=["list-count", "str-length", "array-shape", "dtype", "ndim", "bool", "utf8", "dup-key",
        "depth", "tag"])
def test_malformed_payloads_are_refused_by_name(payload, message):
    with pytest.raises(StateFormatError, match=message.replace("(", r"\(").replace("[", r"\[")):
        decode(b"QCST" + struct.pack("<H", FORMAT_VERSION) + payload)


def test_huge_declared_sizes_allocate_nothing():
    """Counts and shapes claiming terabytes: refused before any allocation."""
    payloads = [b"a\x01\x04" + struct.pack("<IIII", 65535, 65535, 65535, 65535),
                b"b" + struct.pack("<I", 0xFFFFFFFF), b"m" + struct.pack("<I", 0xFFFFFFFF)]
    tracemalloc.start()
    try:
        for p in payloads:
            with pytest.raises(StateFormatError):
                decode(b"QCST" + struct.pack("<H", FORMAT_VERSION) + p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 100_000


def test_another_format_version_and_a_pickle_are_refused():
    with pytest.raises(StateFormatError, match="format version 7; this FMU reads version 1"):
        decode(b"QCST" + struct.pack("<H", 7) + b"N")
    with pytest.raises(StateFormatError, match="no QCST header"):
        decode(pickle.dumps({"a": 1}))
    with pytest.raises(StateFormatError, match="unknown tag"):  # a valid header, then a pickle
        decode(b"QCST" + struct.pack("<H", FORMAT_VERSION) + pickle.dumps({"a": 1}))


def test_conform_holds_a_decoded_state_to_the_units_own_shapes():
    template = sample_state()
    for path, bad, message in [
        (("core", "qt"), np.zeros(17), r"\['qt'\]: array float64 \(17,\), expected array "
                                       r"float64 \(18,\)"),
        (("core", "anchored"), np.zeros(4), "array float64 \\(4,\\), expected array bool"),
        (("phase",), 3.0, "expected a int"),
        (("ok",), 1, "expected a bool"),
        (("legs",), [(1.0, 2.0, 3.0)] * 3, "list of 3, expected list of 4"),
        (("core", "grid"), [0.0, 12, 1e-3], "list of 3, expected tuple of 3"),
        (("strings",), {"other": "x"}, r"keys \['other'\], expected \['label'\]"),
    ]:
        state = decode(encode(template))
        target = state
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = bad
        with pytest.raises(StateFormatError, match=message):
            conform(state, template)
    state = decode(encode(template))
    state["failed"] = "a message"  # None and a str stand for each other
    conform(state, template)


# ----------------------------------------------------------------------- through the binary
@pytest.fixture
def unit(status_py):
    md, d = status_py
    made = []

    def make(name: str) -> LoggedSlave:
        s = LoggedSlave(md, d, "QcStatusPy", name, True)
        s.fmu.setupExperiment(startTime=0.0, stopTime=1.0)
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        made.append(s)
        return s

    yield make, md
    for s in made:
        s.free()


def crafted(guid: str, payload: bytes, version: int = 2) -> bytes:
    return HEADER.pack(b"QCFS", version, guid.encode(), STEP_COMPLETE, 0, 0.0,
                       len(payload)) + payload


class _RunsACommand:
    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def test_a_crafted_state_runs_nothing_and_is_an_error(unit, tmp_path):
    """A state made from modelDescription.xml alone: the right header and GUID, then a pickle
    that would run a shell command."""
    make, md = unit
    s = make("target")
    marker = tmp_path / "ran"
    evil = pickle.dumps({"core": _RunsACommand(str(marker))})
    for payload in (evil, b"QCST" + struct.pack("<H", FORMAT_VERSION) + evil):
        s.log.clear()
        assert status(s.fmu.deSerializeFMUstate, crafted(md.guid, payload)) == fmi2Error
        assert len(s.log) == 1 and s.log[0][0] == fmi2Error, s.log
        assert "StateFormatError" in s.log[0][2], s.log
    assert not marker.exists()


def test_states_of_another_build_or_format_version_are_refused_naming_both(unit):
    make, md = unit
    s = make("target")
    genuine = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
    assert HEADER.unpack_from(genuine)[:2] == (b"QCFS", 2)
    other_guid = "{00000000-0000-0000-0000-000000000000}"
    cases = [(crafted(other_guid, genuine[HEADER.size:]),
              f"of the build with GUID {other_guid}; this FMU is the build with GUID "
              f"{md.guid}"),
             (crafted(md.guid, genuine[HEADER.size:], version=1),
              "format version 1; this FMU reads version 2"),
             (genuine[:-1], f"declares {len(genuine) - HEADER.size} bytes of unit state but "
                            f"{len(genuine) - HEADER.size - 1} follow"),
             (genuine + b"\0", f"but {len(genuine) - HEADER.size + 1} follow")]
    for data, message in cases:
        assert status(s.fmu.deSerializeFMUstate, data) == fmi2Error
        assert message in s.log[-1][2], s.log[-1]


def test_truncated_and_bit_flipped_states_never_crash(unit):
    """Every truncation is an error; 300 random byte changes of a genuine state are either an
    error with a log line or a state of the right shape that restores (never a crash)."""
    make, md = unit
    s = make("target")
    s.fmu.doStep(0.0, 0.01)
    genuine = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
    for n in range(0, len(genuine), 7):
        assert status(s.fmu.deSerializeFMUstate, genuine[:n]) == fmi2Error
    rng = random.Random(20261222)
    refused = 0
    for _ in range(300):
        data = bytearray(genuine)
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        n_logs = len(s.log)
        got = status(s.fmu.deSerializeFMUstate, bytes(data))
        if got == fmi2Error:
            refused += 1
            assert len(s.log) == n_logs + 1
        else:
            assert got == fmi2OK
    assert refused > 100
    # the instance went to the error state on the first refusal: a fresh one restores the
    # genuine state and continues as the original does
    fresh = make("fresh")
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(genuine))
    s2 = make("again")
    s2.fmu.doStep(0.0, 0.01)
    fresh.fmu.doStep(0.01, 0.01)
    s2.fmu.doStep(0.01, 0.01)
    y = next(v.valueReference for v in md.modelVariables if v.name == "y")
    assert fresh.fmu.getReal([y]) == s2.fmu.getReal([y])


def test_the_project_unpickles_nothing():
    """No file the project reads (results, sweep tables, FMU states) goes through pickle: no
    module outside tests/ loads pickles, marshal data or .npy files with pickles allowed."""
    root = Path(__file__).resolve().parents[2]
    banned = re.compile(r"\b(pickle\.loads?|marshal\.loads?|shelve\.open|dill\.|"
                        r"cloudpickle\.loads?)\(|allow_pickle\s*=\s*True|^import pickle")
    found = []
    for folder in ("cosim", "plant", "controller", "fmu_shell", "params"):
        for path in (root / folder).rglob("*.py"):
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if banned.search(line):
                    found.append(f"{path.relative_to(root)}:{n}: {line.strip()}")
    assert found == []
