"""FMU states of the C-law FMUs (fmu_shell/cunit/unit.c, its image format in the file's
docstring): get/set and serialize/deserialize, in the same and in a fresh instance, continue
bit for bit as the uninterrupted run (FMI 2.0 and 3.0, mid-hold of a slower sample period,
the C StandPD too); crafted, truncated, oversized, other-format, other-law, other-version,
other-GUID images and images with impossible values or a law state the law refuses are
refused with one log line naming what is wrong, and change nothing."""

from __future__ import annotations

import struct

import pytest
from cunit_support import Logged2, Logged3, status
from fmpy.fmi2 import fmi2Error
from fmpy.fmi3 import fmi3Error

H = 1e-3
HEADER, SHELL = 176, 56  # the image's fixed parts (unit.c)


def inputs(n: int) -> tuple[list[float], bool]:
    """The inputs of step n: q[1], q[2], dq[1], dq[2], u_des and contact."""
    return [0.01 * n, -0.003 * n * n, 0.2 - 0.01 * n, 0.05, 0.25 + 0.002 * n], n % 4 == 1


def bits(values) -> bytes:
    return b"".join(struct.pack("<d", float(x)) for x in values)


class Run:
    """One instance driven step by step with :func:`inputs` (FMI 2.0 or 3.0)."""

    def __init__(self, s, fmi3: bool) -> None:
        self.s, self.f, self.fmi3 = s, s.fmu, fmi3
        v = s.vr
        if "effort" not in v:  # StandPD: its torques
            self.reals = [v["T"]] if fmi3 else [v[f"T[{j}]"] for j in range(1, 13)]
        elif fmi3:
            self.reals = [v["T"], v["effort"], v["F"]]
        else:
            self.reals = [v[n] for n in ("T[1]", "T[2]", "effort", "F[1]", "F[2]")]

    def start(self, sample_period: float | None = None) -> Run:
        """Set up at t = 0 and initialized (with this sample period)."""
        if self.fmi3:
            self.f.enterInitializationMode(startTime=0.0)
        else:
            self.f.setupExperiment(startTime=0.0)
            self.f.enterInitializationMode()
        if sample_period:
            self.f.setFloat64([self.s.vr["control.sample_period"]], [sample_period]) \
                if self.fmi3 else self.f.setReal([self.s.vr["control.sample_period"]],
                                                 [sample_period])
        self.f.exitInitializationMode()
        return self

    def step(self, n: int) -> bytes:
        v, (x, contact) = self.s.vr, inputs(n)
        if self.fmi3:
            self.f.setFloat64([v["q"], v["dq"], v["u_des"]], x)
            self.f.setBoolean([v["contact"]], [contact])
            self.f.doStep(n * H, H)
            return bits(self.f.getFloat64(self.reals, 5)) + bytes(self.f.getInt64([v["phase"]]))
        self.f.setReal([v["q[1]"], v["q[2]"], v["dq[1]"], v["dq[2]"], v["u_des"]], x)
        self.f.setBoolean([v["contact[1]"]], [contact])
        self.f.doStep(n * H, H)
        return bits(self.f.getReal(self.reals)) + bytes(self.f.getInteger([v["phase"]]))

    def steps(self, a: int, b: int) -> list[bytes]:
        return [self.step(n) for n in range(a, b)]

    def get(self):
        return self.f.getFMUState() if self.fmi3 else self.f.getFMUstate()

    def set(self, state) -> None:
        self.f.setFMUState(state) if self.fmi3 else self.f.setFMUstate(state)

    def serialize(self, state) -> bytes:
        return self.f.serializeFMUState(state) if self.fmi3 else self.f.serializeFMUstate(state)

    def deserialize(self, data: bytes):
        return (self.f.deserializeFMUState(data) if self.fmi3
                else self.f.deSerializeFMUstate(data))


@pytest.fixture
def runs(cdir):
    made = []

    def make(fmi_version: str, model: str = "QcTestLaw", name: str = "qc") -> Run:
        cls = Logged3 if fmi_version == "3.0" else Logged2
        s = cls(cdir(model, fmi_version), name=name)
        made.append(s)
        return Run(s, fmi_version == "3.0")

    yield make
    for s in made:
        s.free()


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("sample_period", [None, 3e-3], ids=["every-step", "mid-hold"])
def test_restore_and_continue_equals_the_uninterrupted_run(runs, fmi_version, sample_period):
    a = runs(fmi_version).start(sample_period)
    a.steps(0, 11)  # 11 steps: with Ts = 3 h the state lies inside a hold
    state = a.get()
    data = a.serialize(state)
    first = a.steps(11, 40)
    a.set(state)  # back to t = 11 h in the same instance
    assert a.steps(11, 40) == first
    b = runs(fmi_version, name="fresh")  # a fresh instance, never initialized
    b.set(b.deserialize(data))
    assert b.steps(11, 40) == first
    assert a.serialize(a.get()) == b.serialize(b.get())  # the same state, byte for byte


def test_state_taken_before_initialization_restores_the_start(runs):
    a = runs("2.0")
    a.f.setupExperiment(startTime=0.0)
    state = a.get()
    a.f.enterInitializationMode()
    a.f.exitInitializationMode()
    expected = a.steps(0, 5)
    a.set(state)  # instantiated again, experiment set up
    a.f.enterInitializationMode()
    a.f.exitInitializationMode()
    assert a.steps(0, 5) == expected


def test_c_standpd_state_round_trip(runs):
    a = runs("2.0", "StandPD")
    a.f.setupExperiment(startTime=0.0)
    a.f.enterInitializationMode()
    a.f.exitInitializationMode()
    v = a.s.vr
    q = [v[f"q[{i}]"] for i in range(1, 19)]
    torques = [v[f"T[{j}]"] for j in range(1, 13)]

    def go(n0, n1):
        out = []
        for n in range(n0, n1):
            a.f.setReal(q, [0.001 * n * i for i in range(18)])
            a.f.doStep(n * H, H)
            out.append(bits(a.f.getReal(torques)))
        return out

    go(0, 7)
    data = a.serialize(a.get())
    first = go(7, 20)
    a = runs("2.0", "StandPD", name="fresh")  # go() now drives the fresh instance
    a.set(a.deserialize(data))
    assert go(7, 20) == first


# ----------------------------------------------------------------------------- refusals


def image(runs) -> tuple[Run, bytes]:
    """A running instance and an image of its state after 5 steps."""
    a = runs("2.0").start()
    a.steps(0, 5)
    return a, a.serialize(a.get())


def layout(md) -> tuple[int, int]:
    """The numbers of doubles and int32 in an image of this FMU: every Real scalar and every
    Integer output (diagnostics are doubles), the other Integer, Boolean, String scalars."""
    reals = sum(v.type == "Real" or (v.type == "Integer" and v.causality == "output")
                for v in md.modelVariables)
    return reals, len(md.modelVariables) - reals


def patched(data: bytes, offset: int, fmt: str, value) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, offset, value)
    return bytes(b)


def slot(md, name: str) -> int:
    """Index of a scalar in the image's doubles (layout.h: Real parameters, q, dq, commands,
    torques, diagnostics) or int32 (other parameters, contact)."""
    order = {"parameter": 0, "q": 1, "dq": 2, "command": 3, "T": 4, "diag": 5}

    def group(v):
        if v.causality == "parameter":
            return order["parameter"]
        base = v.name.split("[")[0]
        if v.causality == "input":
            return order.get(base, order["command"])
        return order["T"] if base == "T" else order["diag"]

    target = next(v for v in md.modelVariables if v.name == name)
    is_real = target.type == "Real" or (target.type == "Integer" and target.causality == "output")
    same = [v for v in md.modelVariables
            if (v.type == "Real" or (v.type == "Integer" and v.causality == "output")) == is_real]
    same.sort(key=lambda v: (group(v), v.valueReference))
    return [v.name for v in same].index(name)


def test_image_size_is_the_documented_layout(runs):
    a, data = image(runs)
    reals, ints = layout(a.s.md)
    state_size = struct.unpack_from("<I", data, 164)[0]
    assert len(data) == HEADER + SHELL + 8 * reals + 4 * ints + state_size
    assert struct.unpack_from("<IIII", data, 152) == (reals, ints, 56, state_size)
    assert data[:8] == b"QCUNITFS" and data[16:25] == b"QcTestLaw"
    q1 = HEADER + SHELL + 8 * slot(a.s.md, "q[1]")
    assert struct.unpack_from("<d", data, q1)[0] == inputs(4)[0][0]


def _refusals(md, data: bytes) -> list[tuple[str, bytes, str]]:
    reals, ints = layout(md)
    at_reals, at_ints = HEADER + SHELL, HEADER + SHELL + 8 * reals
    at_law = at_ints + 4 * ints
    guid = md.guid
    return [
        ("truncated", data[:-1], f"{len(data) - 1} bytes: truncated (an FMU state of QcTestLaw "
         f"has {len(data)} bytes)"),
        ("oversized", data + b"\0", f"{len(data) + 1} bytes: oversized"),
        ("header-only", data[:100], f"100 bytes: truncated (an FMU state of QcTestLaw has "
         f"{len(data)} bytes, its header alone 176)"),
        ("empty", b"", "0 bytes: truncated"),
        ("magic", b"X" + data[1:], "the bytes are no FMU state of a quadcosim C-law FMU"),
        ("format", patched(data, 8, "<I", 2), "FMU state format version 2; this FMU reads "
         "version 1"),
        ("byte-order", patched(data, 12, ">I", 0x01020304) if struct.pack("=I", 1) == b"\1\0\0\0"
         else patched(data, 12, "<I", 0x01020304), "made on a machine of another byte order"),
        ("law", patched(data, 16, "9s", b"XcTestLaw"), "the FMU state is of control law "
         "XcTestLaw; this FMU's law is QcTestLaw"),
        ("state-version", patched(data, 84, "<I", 4), "the FMU state is of control law "
         "QcTestLaw with api_version 1, state_version 4; this FMU's law has api_version 1, "
         "state_version 3"),
        ("guid", patched(data, 89, "s", b"X"), f"is of the model with GUID {{X{guid[2:]}; this "
         f"FMU's GUID is {guid}"),
        ("sizes", patched(data, 152, "<I", reals + 1), f"the FMU state holds {reals + 1} "
         f"doubles, {ints} integers"),
        ("declared-size", patched(data, 168, "<Q", len(data) + 8), f"the FMU state declares "
         f"{len(data) + 8} bytes; this FMU's have {len(data)}"),
        ("machine-state", patched(data, HEADER, "<I", 8), "machine state 8 is none this FMU "
         "can be in"),
        ("flags", patched(data, HEADER + 4, "<I", 64), "unknown flags 0x40"),
        ("grid", patched(data, HEADER + 32, "<d", -1.0), "inconsistent time grid"),
        ("nan-input", patched(data, at_reals + 8 * slot(md, "q[1]"), "<d", float("nan")),
         "FMU state: q[1] = nan is not a value it can have"),
        ("inf-output", patched(data, at_reals + 8 * slot(md, "T[2]"), "<d", float("inf")),
         "FMU state: T[2] = inf is not a value it can have"),
        ("half-phase", patched(data, at_reals + 8 * slot(md, "phase"), "<d", 0.5),
         "FMU state: phase = 0.5 is not a value it can have"),
        ("boolean-2", patched(data, at_ints + 4 * slot(md, "contact[1]"), "<i", 2),
         "FMU state: contact[1] = 2 is not a value it can have"),
        ("choice-5", patched(data, at_ints + 4 * slot(md, "mode.gain_set"), "<i", 5),
         "FMU state: mode.gain_set = 5 is not a value it can have"),
        ("parameter-bound", patched(data, at_reals + 8 * slot(md, "gains.d"), "<d", -1.0),
         "FMU state: parameter gains.d = -1: below its minimum 0 (modelDescription.xml)"),
        ("parameter-law", patched(data, at_reals + 8 * slot(md, "control.sample_period"), "<d",
                                  0.0), "FMU state: control law QcTestLaw refused its "
         "parameters: control.sample_period = 0: expected a finite number > 0"),
        ("law-state", patched(data, at_law + 72, "<i", 7), "FMU state: control law QcTestLaw "
         "cannot continue from it: state phase = 7: expected 0 .. mode.period - 1"),
        ("law-state-params", patched(data, at_law + 24, "<d", 0.75), "FMU state: control law "
         "QcTestLaw cannot continue from it: state parameters"),
    ]


def test_every_crafted_image_is_refused_naming_why(runs, cdir):
    _, data = image(runs)
    from fmpy import read_model_description

    md = read_model_description(str(cdir("QcTestLaw", "2.0")))
    for case, crafted, message in _refusals(md, data):
        b = runs("2.0", name=case).start()
        before = b.f.getReal(b.reals)
        b.s.log.clear()
        assert status(b.f.deSerializeFMUstate, crafted) == fmi2Error, case
        assert len(b.s.log) == 1, (case, b.s.log)
        level, category, text = b.s.log[0]
        assert (level, category) == (fmi2Error, "logStatusError"), case
        assert text.startswith("illegal call: fmi2DeSerializeFMUstate in state stepComplete: "), \
            (case, text)
        assert message in text, (case, text)
        assert b.f.getReal(b.reals) == before, case  # nothing changed
    good = runs("2.0", name="good").start()
    good.set(good.deserialize(data))  # the untouched image is accepted


def test_state_of_another_law_or_model_names_both(runs):
    _, test_law = image(runs)
    std = runs("2.0", "StandPD").start()
    std.s.log.clear()
    assert status(std.f.deSerializeFMUstate, test_law) == fmi2Error
    assert "the FMU state is of control law QcTestLaw; this FMU's law is StandPD" in \
        std.s.log[-1][2]
    three = runs("3.0", name="three").start()  # same law, other FMU (GUID)
    three.s.log.clear()
    assert status(three.f.deserializeFMUState, test_law) == fmi3Error
    assert "the FMU state is of the model with GUID" in three.s.log[-1][2]


def test_serialize_with_a_small_buffer_and_foreign_pointers(runs):
    import ctypes

    a = runs("2.0").start()
    state = a.get()
    size = ctypes.c_size_t()
    a.f.fmi2SerializedFMUstateSize(a.f.component, state, ctypes.byref(size))
    buf = ctypes.create_string_buffer(size.value)
    assert status(a.f.fmi2SerializeFMUstate, a.f.component, state, buf, size.value - 1) == \
        fmi2Error
    assert f"size {size.value - 1} is less than the {size.value} bytes " \
        "fmi2SerializedFMUstateSize gives" in a.s.log[-1][2]
    b = runs("2.0", name="b").start()
    fake = ctypes.create_string_buffer(64)
    assert status(b.f.fmi2SetFMUstate, b.f.component, ctypes.cast(fake, ctypes.c_void_p)) == \
        fmi2Error
    assert "the FMU state was not made by this instance's get or deserialize function" in \
        b.s.log[-1][2]
    c = runs("2.0", name="c").start()
    assert status(c.f.fmi2DeSerializeFMUstate, c.f.component, None, 10,
                  ctypes.byref(ctypes.c_void_p())) == fmi2Error
    assert "the serialized state or the FMU state pointer is NULL" in c.s.log[-1][2]
    a.f.freeFMUstate(state)
