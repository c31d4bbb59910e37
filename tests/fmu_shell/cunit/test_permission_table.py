"""One permission table, both binaries: every call of the table in every state an importer can
reach, run on the Python-backed binary (fmu_shell/binary/, the test unit QcStatusPy) and on
the C-law shell (fmu_shell/cunit/, the test law QcTestLaw), FMI 2.0 and 3.0, loaded with FMPy.

What each cell must answer comes from the table itself: ``permission_table.c`` includes
fmu_shell/include/permissions.h and prints it (which call in which state; for a set, the rule
of qcp_set_violation for the variable's causality, variability and initial). A call the table
forbids returns Error with one log line "illegal call: FUNCTION in state STATE: ..." naming
the states it is allowed in (or the set rule); an allowed call is answered OK. Reads of every
kind of variable in Initialization Mode are among the allowed ones (as the Reference-FMUs
answer them). And the two binaries answer every cell identically: the same status and the
same message, the variable's name aside.

A second table of illegal arguments (unknown value references, NULL arrays, NaN and infinite
inputs, wrong types, FMI 3.0 nValues that do not match, NULL and foreign FMU states, NULL output
arguments of fmi3DoStep) is refused by both binaries with Error and one "illegal call" line.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from cunit_support import Logged2, Logged3, status
from fmpy.fmi2 import fmi2Error, fmi2OK, fmi2Terminated
from quadcosim.cosim.export import c_unit

sys.path.insert(0, str(Path(__file__).parent.parent / "sanitize"))
from binary_sanitize_support import fmu_of

HERE = Path(__file__).parent
H = 1e-3
ERROR = fmi2Error  # fmi3Error has the same number
#: the state codes of permissions.h an importer reaches with legal calls and one illegal one
REACHABLE = {"instantiated": 0, "init": 2, "step": 3, "terminated": 6, "error": 7}
DEFAULT_INITIAL = {"parameter": "exact", "calculatedParameter": "calculated", "input": "none",
                   "output": "calculated", "local": "calculated", "independent": "none"}
VARIABILITY = ("constant", "fixed", "tunable", "discrete", "continuous")
INITIAL = ("none", "exact", "approx", "calculated")


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> dict:
    """permissions.h as printed by permission_table.c."""
    exe = tmp_path_factory.mktemp("table") / "permission_table"
    subprocess.run([c_unit.c_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-I",
                    str(c_unit.FMI_INCLUDE), "-o", str(exe),
                    str(HERE.parent / "permission_table.c")], check=True)
    return json.loads(subprocess.run([str(exe)], capture_output=True, text=True,
                                     check=True).stdout)


@dataclass
class Unit:
    """One binary's test unit, instantiated once and reset between cells."""

    kind: str
    version: str
    s: object
    reals: dict = field(default_factory=dict)  # (causality, variability, initial) -> var

    @property
    def fmu(self):
        return self.s.fmu

    def prepare(self, state: str) -> None:
        f, v3 = self.fmu, self.version == "3.0"
        f.reset()
        if not v3:
            f.setupExperiment(startTime=0.0, stopTime=1.0)
        if state == "instantiated":
            return
        if v3:
            f.enterInitializationMode(startTime=0.0, stopTime=1.0)
        else:
            f.enterInitializationMode()
        if state == "init":
            return
        f.exitInitializationMode()
        if state == "terminated":
            f.doStep(0.0, H)
            f.terminate()
        elif state == "error":
            assert status(f.doStep, 0.5, H) == ERROR


def _unzip(fmu: Path, where: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


@pytest.fixture(scope="module")
def units(cfmu, tmp_path_factory):
    """``units(version) -> {"python": Unit, "c": Unit}``."""
    made: dict = {}

    def get(version: str) -> dict:
        if version not in made:
            pair = {}
            for kind, fmu in (("python", fmu_of("status", version)),
                              ("c", cfmu("QcTestLaw", version))):
                d = _unzip(fmu, tmp_path_factory.mktemp(f"{kind}{version[0]}"))
                s = (Logged2 if version == "2.0" else Logged3)(d, name=kind)
                u = Unit(kind, version, s)
                for var in s.md.modelVariables:
                    if var.type in ("Real", "Float64") and var.causality != "independent":
                        # inputs have no initial (FMPy fills one in for them)
                        initial = ("none" if var.causality == "input"
                                   else var.initial or DEFAULT_INITIAL[var.causality])
                        key = (var.causality, var.variability or "continuous", initial)
                        u.reals.setdefault(key, var)
                pair[kind] = u
            made[version] = pair
        return made[version]

    yield get
    for pair in made.values():
        for u in pair.values():
            u.s.free()


def _count(var) -> int:
    dims = getattr(var, "dimensions", None) or []
    n = 1
    for d in dims:
        n *= int(d.start)
    return n


def _set_values(var) -> list[float]:
    n = _count(var)
    if var.causality == "parameter" and var.start is not None:
        return [float(x) for x in str(var.start).split()][:n] or [0.0] * n
    return [0.1] * n


def _calls(version: str, key, var) -> list[tuple[str, str, object]]:
    """(table row, FMI function, call) of the cells of one version; GET and SET of the
    variable `var` of class `key` when given."""
    if version == "2.0":
        calls = [
            ("SET_DEBUG_LOGGING", "fmi2SetDebugLogging", lambda f: f.setDebugLogging(True, [])),
            ("SETUP_EXPERIMENT", "fmi2SetupExperiment",
             lambda f: f.setupExperiment(startTime=0.0, stopTime=1.0)),
            ("ENTER_INITIALIZATION", "fmi2EnterInitializationMode",
             lambda f: f.enterInitializationMode()),
            ("EXIT_INITIALIZATION", "fmi2ExitInitializationMode",
             lambda f: f.exitInitializationMode()),
            ("DO_STEP", "fmi2DoStep", lambda f: f.doStep(0.0, H)),
            ("CANCEL_STEP", "fmi2CancelStep", lambda f: f.cancelStep()),
            ("GET_STATUS", "fmi2GetBooleanStatus", lambda f: f.getBooleanStatus(fmi2Terminated)),
            ("TERMINATE", "fmi2Terminate", lambda f: f.terminate()),
            ("RESET", "fmi2Reset", lambda f: f.reset()),
            ("FMU_STATE", "fmi2GetFMUstate", lambda f: f.freeFMUstate(f.getFMUstate())),
        ]
        if var is not None:
            calls += [("GET", "fmi2GetReal", lambda f: f.getReal([var.valueReference])),
                      ("SET", "fmi2SetReal",
                       lambda f: f.setReal([var.valueReference], _set_values(var)))]
        return calls
    calls = [
        ("SET_DEBUG_LOGGING", "fmi3SetDebugLogging", lambda f: f.setDebugLogging(True, [])),
        ("ENTER_INITIALIZATION", "fmi3EnterInitializationMode",
         lambda f: f.enterInitializationMode(startTime=0.0, stopTime=1.0)),
        ("EXIT_INITIALIZATION", "fmi3ExitInitializationMode",
         lambda f: f.exitInitializationMode()),
        ("DO_STEP", "fmi3DoStep", lambda f: f.doStep(0.0, H)),
        ("TERMINATE", "fmi3Terminate", lambda f: f.terminate()),
        ("RESET", "fmi3Reset", lambda f: f.reset()),
        ("FMU_STATE", "fmi3GetFMUState", lambda f: f.freeFMUState(f.getFMUState())),
        ("GET", "fmi3GetFloat32", lambda f: f.getFloat32([], 0)),  # a type with no variable
        ("SET", "fmi3SetInt32", lambda f: f.setInt32([], [])),
    ]
    if var is not None:
        n = _count(var)
        calls += [("GET", "fmi3GetFloat64", lambda f: f.getFloat64([var.valueReference], n)),
                  ("SET", "fmi3SetFloat64",
                   lambda f: f.setFloat64([var.valueReference], _set_values(var)))]
    return calls


def _expected(table: dict, version: str, state: int, row: str, key) -> str | None:
    """None if the table allows the cell, else the rule its message must hold."""
    v3 = version == "3.0"
    names = [s[int(v3)] for s in table["states"]]
    allowed = table["allowed"][row]
    if state not in allowed:
        if not allowed:
            return ""  # a call of no state: its own reason
        where = ", ".join(names[s] for s in allowed if names[s])
        return f"allowed only in state(s) {where} ({table['rules'][int(v3)]})"
    if row == "SET" and key is not None:
        caus, var, init = key
        for st, c, va, ini, f3, why in table["set"]:
            if (st, c, va, ini, f3) == (state, caus, VARIABILITY.index(var),
                                         INITIAL.index(init), int(v3)):
                return None if why is None else f"(causality {caus}): {why}"
        raise AssertionError(f"no set rule for {key} in state {state}")
    return None


def _answer(u: Unit, state: str, fn: str, call, var) -> tuple[int, tuple[str, ...]]:
    u.prepare(state)
    u.s.log.clear()
    st = status(call, u.fmu)
    lines = [m for level, _, m in u.s.log if m.startswith("illegal call: ") or level >= ERROR]
    if var is not None:
        # the variable's name, with the element an FMI 3.0 array's message names (T[1])
        name = re.compile(rf"(?<![\w.]){re.escape(var.name)}(\[\d+\])?(?![\w\[])")
        lines = [name.sub("VAR", m) for m in lines]
    return st, tuple(lines)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_both_binaries_answer_the_table_identically(table, units, version):
    pair = units(version)
    shared = sorted(set(pair["python"].reals) & set(pair["c"].reals))
    assert ("input", "continuous", "none") in shared and len(shared) >= 2, shared
    v3 = version == "3.0"
    names = [s[int(v3)] for s in table["states"]]
    cells = 0
    read_in_init = set()
    for key in [None, *shared]:
        for row, fn, _ in _calls(version, key, None if key is None else "x"):
            if key is not None and row not in ("GET", "SET"):
                continue
            if key is not None and fn in ("fmi3GetFloat32", "fmi3SetInt32"):
                continue
            for state, code in REACHABLE.items():
                answers = {}
                for kind, u in pair.items():
                    var = u.reals[key] if key else None
                    call = {f: c for r, f, c in _calls(version, key, var)}[fn]
                    answers[kind] = _answer(u, state, fn, call, var)
                    want = _expected(table, version, code, row, key)
                    st, lines = answers[kind]
                    where = f"{kind} FMI {version}: {fn} in {state} ({key})"
                    if want is None:
                        assert st == fmi2OK and not lines, (where, st, lines)
                        if row == "GET" and state == "init" and key is not None:
                            read_in_init.add((kind, key))
                    else:
                        assert st == ERROR and len(lines) == 1, (where, st, lines)
                        assert lines[0].startswith(f"illegal call: {fn} in state "
                                                   f"{names[code]}: "), (where, lines)
                        assert want in lines[0], (where, want, lines)
                    cells += 1
                assert answers["python"] == answers["c"], (fn, state, key, answers)
    # reads of every shared kind of variable in Initialization Mode answered, by both
    assert read_in_init == {(k, key) for k in ("python", "c") for key in shared}
    rows = len(_calls(version, None, None))
    assert cells == len(pair) * len(REACHABLE) * (rows + 2 * len(shared)), cells


def _null_vr(f, vr, n):
    values = (ctypes.c_double * max(n, 1))()
    if hasattr(f, "fmi3GetFloat64"):
        return f.fmi3GetFloat64(f.component, None, 1, values, n)
    return f.fmi2GetReal(f.component, None, 1, values)


def _null_values(f, vr, n):
    refs = (ctypes.c_uint32 * 1)(vr)
    if hasattr(f, "fmi3GetFloat64"):
        return f.fmi3GetFloat64(f.component, refs, 1, None, n)
    return f.fmi2GetReal(f.component, refs, 1, None)


def _foreign_state(f, vr, n):
    fake = ctypes.create_string_buffer(256)  # no FMU state of this instance
    if hasattr(f, "fmi3SetFMUState"):
        return f.fmi3SetFMUState(f.component, ctypes.cast(fake, ctypes.c_void_p))
    return f.fmi2SetFMUstate(f.component, ctypes.cast(fake, ctypes.c_void_p))


def _null_state(f, vr, n):
    if hasattr(f, "fmi3SetFMUState"):
        return f.fmi3SetFMUState(f.component, None)
    return f.fmi2SetFMUstate(f.component, None)


def _set_real(f, vr, n, x):
    if hasattr(f, "setFloat64"):
        return f.setFloat64([vr], [x] * n)
    return f.setReal([vr], [x])


def _get_integer_of_real(f, vr, n):
    if hasattr(f, "getInt64"):
        return f.getInt64([vr], n)
    return f.getInteger([vr])


def _null_do_step_outputs(f, vr, n):
    if not hasattr(f, "fmi3DoStep"):
        return f.doStep(0.5, H)  # FMI 2.0: a step at a wrong time instead
    return f.fmi3DoStep(f.component, 0.0, H, False, None, None, None, None)


def _wrong_nvalues(f, vr, n):
    if hasattr(f, "getFloat64"):
        return f.getFloat64([vr], n + 1)
    return f.getReal([vr, 10**6])  # FMI 2.0: an unknown one among them


#: (id, call on an FMU in Step Mode with the value reference and element count of an input)
ILLEGAL_ARGUMENTS = [
    ("unknown-value-reference", lambda f, vr, n: f.getReal([10**6]) if hasattr(f, "getReal")
     else f.getFloat64([10**6])),
    ("null-value-references", _null_vr),
    ("null-values", _null_values),
    ("nan-input", lambda f, vr, n: _set_real(f, vr, n, math.nan)),
    ("inf-input", lambda f, vr, n: _set_real(f, vr, n, math.inf)),
    ("wrong-type", _get_integer_of_real),
    ("wrong-count", _wrong_nvalues),
    ("foreign-fmu-state", _foreign_state),
    ("null-fmu-state", _null_state),
    ("null-step-outputs", _null_do_step_outputs),
    ("unknown-log-category", lambda f, vr, n: f.setDebugLogging(True, ["logNoSuchThing"])),
]


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize(("call",), [(c[1],) for c in ILLEGAL_ARGUMENTS],
                         ids=[c[0] for c in ILLEGAL_ARGUMENTS])
def test_illegal_arguments_are_refused_by_both_binaries(units, version, call):
    for kind, u in units(version).items():
        var = u.reals[("input", "continuous", "none")]
        u.prepare("step")
        u.s.log.clear()
        assert status(call, u.fmu, var.valueReference, _count(var)) == ERROR, kind
        illegal = [m for _, _, m in u.s.log if m.startswith("illegal call: ")]
        assert len(u.s.log) == 1 and len(illegal) == 1, (kind, u.s.log)
