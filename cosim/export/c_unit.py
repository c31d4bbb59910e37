"""Build FMUs without Python in them: a control law written in C in our generic FMI shell.

What lives where:

* ``controller/c/`` -- the laws (interface ``controller/c/qc_law.h``: parameter and state
  blocks of plain numbers, the parameter table, diagnostics, init/reset/step/check_state);
* ``fmu_shell/include/`` -- the FMI 2.0 and 3.0 declarations, written for this project from the
  standards' signatures (compile identically against the standard's own headers);
* ``fmu_shell/cunit/`` -- the shell: ``permissions.h`` (which call in which state, one table),
  ``layout.c`` (the law's tables -> FMI variables, the one rule), ``unit.c`` (instance, state
  machine, values, sampling with zero-order hold, FMU state image), ``fmi2.c`` / ``fmi3.c``
  (the two APIs), ``describe.c`` (a build-time program printing the layout as JSON);
* this module -- the build: :func:`build_c_unit_fmu` compiles and runs ``describe.c`` with the
  law, completes the variables from the law's Python FMU class (contract and command
  descriptions, units and start values; ``DefaultExperiment``) and its parameter schema and
  TOML file (start, min, max, unit and doc of every parameter), writes
  ``modelDescription.xml`` (FMI 2.0 or 3.0) and ``qc_unit_config.c`` (GUID, the law, the start
  values and bounds, so the binary starts at its description's start values), compiles the
  binary from the FMU's own ``sources/`` folder (:func:`compile_binary`, one call per target
  platform) and zips everything.

The FMU ships its C sources flat in ``sources/`` (FMI 2.0: ``<SourceFiles>`` in the
description; FMI 3.0: ``sources/buildDescription.xml``), so another machine compiles it with
``cc -std=c99 -shared -fPIC sources/*.c -lm``. Its binaries need libc and libm only.

Other platforms: pass ``targets=`` (one :class:`Target` per binary: compiler, platform folder,
extra flags), e.g. ``cosim.export.toolchains.unit_targets(fmi_version)[0]``.

``quadcosim build`` does not call this yet: :func:`build_c_unit_fmu` is the entry point to wire.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import logging
import math
import re
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import params as _params
from cosim.paths import ROOT

log = logging.getLogger(__name__)

#: the shell's C sources and the FMI declarations
SHELL_DIR = ROOT / "fmu_shell" / "cunit"
FMI_INCLUDE = ROOT / "fmu_shell" / "include"
#: the laws and their interface
LAW_DIR = ROOT / "controller" / "c"
#: shell files every FMU ships, and the API file of each FMI version
SHELL_FILES = ("unit.c", "layout.c", "unit.h", "layout.h", "permissions.h", "unit_config.h")
API_FILES = {"2.0": ("fmi2.c", "fmi2TypesPlatform.h", "fmi2FunctionTypes.h", "fmi2Functions.h"),
             "3.0": ("fmi3.c", "fmi3PlatformTypes.h", "fmi3FunctionTypes.h", "fmi3Functions.h")}
#: the generated file (one per FMU)
CONFIG_FILE = "qc_unit_config.c"
#: flags of every compile (FMU binary and the describe program)
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
#: and of a shared library
LIB_FLAGS = ("-fPIC", "-shared", "-fvisibility=hidden")
#: the native binary's platform folder per FMI version
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: the log categories of our FMUs (fmu_shell/cunit/unit.c)
LOG_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
                  "logAll")
#: schema check -> (min, max, whether +inf is legal) of the model description
_BOUNDS: dict[str, tuple[float | None, float | None, bool]] = {
    "any": (None, None, False),
    "positive": (0.0, None, False),  # > 0: the law's init checks the strict bound
    "nonnegative": (0.0, None, False),
    "unit_interval": (0.0, 1.0, False),
    "nonnegative_or_inf": (0.0, None, True),
}


class CUnitError(RuntimeError):
    """A C-law FMU could not be built; the message names the law and what is wrong."""


@dataclass(frozen=True)
class CLaw:
    """One control law written in C and where the rest of its FMU's description comes from.

    Attributes
    ----------
    model : str
        The law's ``QcLaw.name``: the FMU's model name and model identifier.
    source : Path
        The law's main C file; the C files of the headers it includes (``x.h`` -> ``x.c`` in
        the same folder, followed recursively) are compiled and shipped with it.
    getter : str
        The law's function returning its ``const QcLaw *`` (``qc_standpd_law``).
    fmu_class : str or type
        The Python FMU class of the same unit (``"module:Class"``), read for its contract and
        command blocks, diagnostics, ``PARAMETERS`` (TOML file and schema),
        ``default_experiment``, ``description`` and ``author``.
    """

    model: str
    source: Path
    getter: str
    fmu_class: Any


#: the project's laws, by model name
LAWS: dict[str, CLaw] = {
    "StandPD": CLaw("StandPD", LAW_DIR / "standpd.c", "qc_standpd_law",
                    "controller.standpd.standpd_fmu:StandPD"),
    "RaibertController": CLaw("RaibertController", LAW_DIR / "raibert.c", "qc_raibert_law",
                              "controller.raibert.raibert_fmu:RaibertController"),
    "HopperController": CLaw("HopperController", LAW_DIR / "hopper.c", "qc_hopper_law",
                             "controller.hopper.hopper_fmu:HopperController"),
}


@dataclass(frozen=True)
class Target:
    """One binary of an FMU: the C compiler, the platform folder under ``binaries/`` (FMI 2.0
    ``linux64``, ``win64``, ...; FMI 3.0 ``x86_64-linux``, ``aarch64-linux``, ...) and flags
    added to :data:`CFLAGS` (a cross compiler's ``--target``, ``-march``, ...)."""

    compiler: str
    platform: str
    flags: tuple[str, ...] = ()


def c_compiler() -> str:
    """The machine's C compiler (``$CC``, ``cc`` or ``gcc``), or :class:`CUnitError`."""
    import os

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise CUnitError("no C compiler (cc or gcc on PATH, or $CC): C-law FMUs are built from "
                         "C sources (apt-get install gcc)")
    return cc


def native_target(fmi_version: str) -> Target:
    """The binary this machine builds: its compiler, Linux x86-64."""
    return Target(c_compiler(), PLATFORMS[fmi_version])


def library_suffix(platform: str) -> str:
    """The file name extension of a shared library on ``platform`` (a platform folder)."""
    if "win" in platform:
        return ".dll"
    if "darwin" in platform:
        return ".dylib"
    return ".so"


# --------------------------------------------------------------------------- sources


_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


def law_sources(law: CLaw) -> list[Path]:
    """The law's C and header files: its main file, every header it includes (recursively) and
    the C file beside each such header. Every include must be a plain file name in the law's
    folder (the FMU ships its sources flat)."""
    folder = law.source.parent
    seen: dict[str, Path] = {}
    todo = [law.source]
    while todo:
        path = todo.pop()
        if path.name in seen:
            continue
        if not path.is_file():
            raise CUnitError(f"{law.model}: {path} is missing")
        seen[path.name] = path
        for name in _INCLUDE.findall(path.read_text(encoding="utf-8")):
            if "/" in name or "\\" in name:
                raise CUnitError(f"{law.model}: {path.name} includes \"{name}\": sources are "
                                 "shipped flat, include plain file names")
            header = folder / name
            if not header.is_file():
                continue  # one of the shell's or a standard header: not the law's
            todo.append(header)
            beside = header.with_suffix(".c")
            if beside.is_file():
                todo.append(beside)
    return sorted(seen.values())


def _shell_sources(fmi_version: str) -> list[Path]:
    files = [SHELL_DIR / n for n in SHELL_FILES]
    api = API_FILES[fmi_version]
    files.append(SHELL_DIR / api[0])
    files += [FMI_INCLUDE / n for n in api[1:]]
    return files


# --------------------------------------------------------------------------- the law's tables


def _compile(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CUnitError(f"compiling {what} failed ({' '.join(cmd[:1])}):\n"
                         f"{proc.stderr.strip()[-3000:]}")


def describe(law: CLaw, compiler: str | None = None) -> dict[str, Any]:
    """The law's tables and FMI variables as the shell lays them out (``describe.c`` compiled
    with the law and run): name, sizes, ``variables`` (FMI 2.0 scalars) and ``groups``
    (FMI 3.0 variables)."""
    cc = compiler or c_compiler()
    with tempfile.TemporaryDirectory(prefix="quadcosim_describe_") as tmp:
        exe = Path(tmp) / "describe"
        c_files = [p for p in law_sources(law) if p.suffix == ".c"]
        _compile([cc, *CFLAGS, f"-DQC_LAW_GETTER={law.getter}", "-I", str(SHELL_DIR),
                  "-I", str(LAW_DIR), "-I", str(law.source.parent), "-o", str(exe),
                  str(SHELL_DIR / "describe.c"), str(SHELL_DIR / "layout.c"),
                  *map(str, c_files), "-lm"], f"the describe program of {law.model}")
        proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise CUnitError(f"{law.model}: {proc.stderr.strip()}")
    info = json.loads(proc.stdout)
    if info["name"] != law.model:
        raise CUnitError(f"{law.getter}() is the law {info['name']!r}, expected {law.model!r}")
    return info


# --------------------------------------------------------------------------- variables


@dataclass
class Variable:
    """One FMI 2.0 scalar of a C-law FMU, complete for the model description and the
    generated start values."""

    name: str
    type: str  # Real, Integer, Boolean, String
    causality: str
    variability: str
    initial: str | None  # written only when not None
    start: Any = None  # None: no start (calculated outputs); else float, int, bool or str
    unit: str | None = None
    description: str = ""
    min: float | None = None
    max: float | None = None
    infinite_ok: bool = False
    choices: tuple[str, ...] = ()


@dataclass
class Model:
    """What one C-law FMU is: its law, description attributes, variables and FMI 3.0
    variables (``groups``: name, first scalar, count, is array)."""

    law: CLaw
    info: dict[str, Any]
    description: str
    author: str
    default_experiment: dict[str, str]
    variables: list[Variable]
    groups: list[tuple[str, int, int, bool]]
    sources: list[Path] = field(default_factory=list)


def _fmu_class(law: CLaw) -> Any:
    if not isinstance(law.fmu_class, str):
        return law.fmu_class
    module, _, name = law.fmu_class.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise CUnitError(f"{law.model}: cannot import its Python FMU class {law.fmu_class}: "
                         f"{exc}") from exc


def _blocks_by_name(blocks) -> dict[str, Any]:
    return {b.name: b for b in blocks}


def _element_names(block) -> list[str]:
    return [block.name] if block.n is None else [f"{block.name}[{i}]"
                                                 for i in range(1, block.n + 1)]


def _parameter_tables(law: CLaw, cls: Any) -> tuple[dict[str, Any], dict[str, str],
                                                     dict[str, Any]]:
    """``(values, docs, metadata)`` of the law's parameter file, by FMI scalar name."""
    try:
        _rel, path, schema = cls.PARAMETERS
    except (AttributeError, ValueError) as exc:
        raise CUnitError(f"{law.model}: its FMU class has no PARAMETERS = (relative path, "
                         "file, schema)") from exc
    try:
        loaded = _params.load(path, schema)
    except _params.ParameterError as exc:
        raise CUnitError(f"{law.model}: {exc}") from exc
    docs = _params.docs(path)
    meta = _params.leaf_metadata(schema)
    values: dict[str, Any] = {}
    out_docs: dict[str, str] = {}
    out_meta: dict[str, Any] = {}
    for key, value in _params.flatten(loaded).items():
        names = ([f"{key}[{i}]" for i in range(1, len(value) + 1)]
                 if isinstance(value, tuple) else [key])
        items = value if isinstance(value, tuple) else (value,)
        for n, v in zip(names, items, strict=True):
            values[n], out_docs[n], out_meta[n] = v, docs.get(key, ""), meta[key]
    return values, out_docs, out_meta


def _unit(unit: str | None) -> str | None:
    return None if not unit or unit == "-" else unit


def collect(law: CLaw, compiler: str | None = None) -> Model:
    """Everything the model description and the generated start values of ``law`` need: the
    shell's layout (:func:`describe`) completed from the Python FMU class and the parameter
    schema, each cross-checked against the other (names, kinds, sizes)."""
    info = describe(law, compiler)
    cls = _fmu_class(law)
    contract = _blocks_by_name(getattr(cls, "CONTRACT", ()))
    commands = list(getattr(cls, "COMMANDS", ()))
    diagnostics = [b for b, _ in getattr(cls, "DIAGNOSTICS", ())]
    values, docs, meta = _parameter_tables(law, cls)
    where = f"{law.model} (C law {law.source.name} vs {cls.__name__})"

    for block, n in (("q", info["n_q"]), ("dq", info["n_q"]), ("contact", info["n_contact"]),
                     ("T", info["n_torque"])):
        b = contract.get(block)
        if b is None or (b.n or 1) != n:
            raise CUnitError(f"{where}: the law has {block}[1..{n}], the Python FMU "
                             f"{'none' if b is None else f'{block}[1..{b.n}]'}")
    law_commands = [v["name"] for v in info["variables"] if v["role"] == "command"]
    if law_commands != [b.name for b, _ in commands]:
        raise CUnitError(f"{where}: commands {law_commands} vs {[b.name for b, _ in commands]}")
    law_diag = [v["name"] for v in info["variables"] if v["role"] == "diagnostic"]
    py_diag = [n for b in diagnostics for n in _element_names(b)]
    if law_diag != py_diag:
        raise CUnitError(f"{where}: diagnostics {law_diag} vs {py_diag}")
    law_params = [v["name"] for v in info["variables"] if v["role"] == "parameter"]
    missing = [n for n in values if n not in law_params]
    extra = [n for n in law_params if n not in values]
    if missing or extra:
        raise CUnitError(f"{where}: parameters of the schema the law lacks: {missing or 'none'}; "
                         f"of the law the schema lacks: {extra or 'none'}")

    command_blocks = {b.name: (b, start) for b, start in commands}
    diag_kind = {n: b.kind for b in diagnostics for n in _element_names(b)}
    kind_of_type = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
    variables: list[Variable] = []
    for v in info["variables"]:
        name, role, typ = v["name"], v["role"], v["type"]
        var = Variable(name, typ, v["causality"], v["variability"], None)
        if role == "parameter":
            var.initial = "exact"
            md = meta[name]
            if md["kind"] is not kind_of_type[typ]:
                raise CUnitError(f"{where}: parameter {name} is a {typ} in the law, a "
                                 f"{md['kind'].__name__} in the schema")
            if typ == "String" and tuple(md["choices"] or ()) != tuple(v["choices"]):
                raise CUnitError(f"{where}: parameter {name} has the choices {v['choices']} in "
                                 f"the law, {md['choices']} in the schema")
            var.start, var.description, var.unit = values[name], docs[name], _unit(md["unit"])
            var.choices = tuple(v.get("choices", ()))
            if typ in ("Real", "Integer"):
                var.min, var.max, var.infinite_ok = _BOUNDS[md["check"]]
                if typ == "Integer":  # whole numbers: > 0 is >= 1
                    var.infinite_ok = False
                    if md["check"] == "positive":
                        var.min = 1.0
            if typ != "Real":
                var.unit = None
        elif role in ("q", "dq", "contact", "torque"):
            b = contract["T" if role == "torque" else role]
            var.description, var.unit = b.description, _unit(b.unit) if typ == "Real" else None
            if role != "torque":
                var.start = False if typ == "Boolean" else 0.0
        elif role == "command":
            b, start = command_blocks[name]
            var.description, var.unit, var.start = b.description, _unit(b.unit), float(start)
        else:  # diagnostic: the law's words
            want = "Integer" if typ == "Integer" else "Real"
            if diag_kind[name] != want:
                raise CUnitError(f"{where}: diagnostic {name} is {typ} in the law, "
                                 f"{diag_kind[name]} in the Python FMU")
            var.description = v.get("description", "")
            var.unit = _unit(v.get("unit")) if typ == "Real" else None
        variables.append(var)
    groups = [(g["name"], g["first"], g["count"], g["is_array"]) for g in info["groups"]]
    de = getattr(cls, "default_experiment", None)
    experiment = {}
    for attr, key in (("start_time", "startTime"), ("stop_time", "stopTime"),
                      ("step_size", "stepSize"), ("tolerance", "tolerance")):
        value = getattr(de, attr, None)
        if value is not None:
            experiment[key] = repr(float(value))
    return Model(law, info, info["description"] or getattr(cls, "description", ""),
                 getattr(cls, "author", "quadcosim"), experiment, variables, groups)


# --------------------------------------------------------------------------- descriptions


def _quadcosim_version() -> str:
    try:
        return version("quadcosim")
    except PackageNotFoundError:  # pragma: no cover - the project is always installed
        return "unknown"


def generation_tool() -> str:
    """The ``generationTool`` of our C-law FMUs."""
    return f"quadcosim {_quadcosim_version()} (C-law FMU shell fmu_shell/cunit)"


def _xs_double(x: float) -> str:
    """``x`` as xs:double text that reads back exactly: Python's shortest repr, without a
    trailing ``.0`` (``100``, ``0.001``), ``INF`` for infinity."""
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _start_text(var: Variable, value: Any) -> str:
    if var.type == "Boolean":
        return "true" if value else "false"
    if var.type == "Integer":
        return str(int(value))
    if var.type == "Real":
        return _xs_double(value)
    return str(value)


def _units(model: Model) -> list[str]:
    return sorted({v.unit for v in model.variables if v.unit})


def _common_root(model: Model, fmi_version: str, guid: str) -> ET.Element:
    attrs = {"fmiVersion": fmi_version, "modelName": model.law.model}
    attrs["guid" if fmi_version == "2.0" else "instantiationToken"] = guid
    attrs.update({"description": model.description, "author": model.author,
                  "version": _quadcosim_version(), "generationTool": generation_tool(),
                  "variableNamingConvention": "structured"})
    if fmi_version == "2.0":
        attrs["numberOfEventIndicators"] = "0"
    return ET.Element("fmiModelDescription", attrs)


def _tail(root: ET.Element, model: Model, fmi_version: str) -> None:
    units = _units(model)
    if units:
        defs = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(defs, "Unit", {"name": u})
    cats = ET.SubElement(root, "LogCategories")
    for c in LOG_CATEGORIES:
        status = c.removeprefix("logStatus")
        text = ("Log all messages." if c == "logAll"
                else f"Log messages with fmi{fmi_version[0]}{status} status.")
        ET.SubElement(cats, "Category", {"name": c, "description": text})
    if model.default_experiment:
        ET.SubElement(root, "DefaultExperiment", model.default_experiment)


def _bounds(el: ET.Element, var: Variable) -> None:
    if var.unit:
        el.set("unit", var.unit)
    if var.min is not None:
        el.set("min", _start_text(var, var.min))
    if var.max is not None:
        el.set("max", _start_text(var, var.max))


def description_fmi2(model: Model, guid: str, source_files: Sequence[str]) -> bytes:
    """``modelDescription.xml`` of the FMI 2.0 FMU (``source_files``: the C files of
    ``sources/``)."""
    root = _common_root(model, "2.0", guid)
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model.law.model, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", {"name": name})
    _tail(root, model, "2.0")
    mv = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(model.variables):
        attrs = {"name": var.name, "valueReference": str(vr)}
        if var.description:
            attrs["description"] = var.description
        attrs["causality"] = var.causality
        attrs["variability"] = var.variability
        if var.initial:
            attrs["initial"] = var.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        typed = ET.SubElement(sv, var.type)
        if var.start is not None:
            typed.set("start", _start_text(var, var.start))
        if var.type in ("Real", "Integer"):
            _bounds(typed, var)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [i for i, v in enumerate(model.variables) if v.causality == "output"]
    out = ET.SubElement(ms, "Outputs")
    for i in outputs:  # no direct feedthrough (sampled law)
        ET.SubElement(out, "Unknown", {"index": str(i + 1), "dependencies": ""})
    init = ET.SubElement(ms, "InitialUnknowns")
    for i in outputs:
        ET.SubElement(init, "Unknown", {"index": str(i + 1), "dependencies": ""})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


_FMI3_TYPE = {"Real": "Float64", "Integer": "Int64", "Boolean": "Boolean", "String": "String"}
_FMI3_DEFAULT_VARIABILITY = {"Float64": "continuous", "Int64": "discrete",
                             "Boolean": "discrete", "String": "discrete"}


def description_fmi3(model: Model, guid: str) -> bytes:
    """``modelDescription.xml`` of the FMI 3.0 FMU: arrays for the vectors, ``time`` last."""
    root = _common_root(model, "3.0", guid)
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model.law.model, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false", "providesEvaluateDiscreteStates": "false"})
    _tail(root, model, "3.0")
    mv = ET.SubElement(root, "ModelVariables")
    outputs = []
    for vr, (name, first, count, is_array) in enumerate(model.groups):
        var = model.variables[first]
        kind = _FMI3_TYPE[var.type]
        attrs = {"name": name, "valueReference": str(vr)}
        if var.description:
            attrs["description"] = var.description
        attrs["causality"] = var.causality
        if var.variability != _FMI3_DEFAULT_VARIABILITY[kind]:
            attrs["variability"] = var.variability
        if var.initial:
            attrs["initial"] = var.initial
        el = ET.SubElement(mv, kind, attrs)
        if kind in ("Float64", "Int64"):
            _bounds(el, var)
        members = model.variables[first:first + count]
        if var.start is not None:
            if kind == "String":
                for m in members:
                    ET.SubElement(el, "Start", {"value": str(m.start)})
            else:
                el.set("start", " ".join(_start_text(m, m.start) for m in members))
        if is_array:
            ET.SubElement(el, "Dimension", {"start": str(count)})
        if var.causality == "output":
            outputs.append(vr)
    ET.SubElement(mv, "Float64", {"name": "time", "valueReference": str(len(model.groups)),
                                  "causality": "independent", "variability": "continuous",
                                  "description": "simulation time"})
    ms = ET.SubElement(root, "ModelStructure")
    for vr in outputs:
        ET.SubElement(ms, "Output", {"valueReference": str(vr), "dependencies": ""})
    for vr in outputs:
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr), "dependencies": ""})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_description(model: Model, c_files: Sequence[str]) -> bytes:
    """``sources/buildDescription.xml`` (FMI 3.0): the C files of ``sources/`` and libm."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    bc = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model.law.model})
    sfs = ET.SubElement(bc, "SourceFileSet", {"language": "C99"})
    for name in c_files:
        ET.SubElement(sfs, "SourceFile", {"name": name})
    ET.SubElement(bc, "Library", {"name": "m", "external": "true",
                                  "description": "libm, the C mathematics library"})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# --------------------------------------------------------------------------- generated C


def _c_string(s: str) -> str:
    out = []
    for ch in s.encode("utf-8"):
        c = chr(ch)
        if c in '"\\':
            out.append("\\" + c)
        elif 32 <= ch < 127:
            out.append(c)
        else:
            out.append(f"\\{ch:03o}")
    return '"' + "".join(out) + '"'


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return float(x).hex()  # exact: the binary starts at the description's value bit for bit


def config_c(model: Model, guid: str) -> str:
    """``qc_unit_config.c``: the model's identity, its law and every scalar's start value and
    bounds (unit_config.h), generated from the same :class:`Model` as the description."""
    lines = [
        f"/* Generated by cosim/export/c_unit.py for {model.law.model}: do not edit. */",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        '#include "unit_config.h"',
        "",
        f"const char qcu_guid[] = {_c_string(guid)};",
        f"const char qcu_model_identifier[] = {_c_string(model.law.model)};",
        f"const QcLaw *{model.law.getter}(void);",
        f"const QcLaw *qcu_law(void) {{ return {model.law.getter}(); }}",
        "",
        "const QcuStart qcu_start[] = {",
    ]
    for var in model.variables:
        start, string = "0.0", "NULL"
        if var.type == "String":
            string = _c_string(str(var.start))
        elif var.start is not None:
            start = _c_double(float(var.start))
        lo = _c_double(var.min) if var.min is not None else "0.0"
        hi = _c_double(var.max) if var.max is not None else "0.0"
        lines.append(f"    {{{_c_string(var.name)}, {start}, {string}, "
                     f"{int(var.min is not None)}, {int(var.max is not None)}, {lo}, {hi}, "
                     f"{int(var.infinite_ok)}}},")
    lines += ["};", "const size_t qcu_n_start = sizeof qcu_start / sizeof qcu_start[0];", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------- compiling


def compile_binary(compiler: str, platform: str, extra_flags: Sequence[str], sources: Path,
                   model_identifier: str, dest: Path) -> Path:
    """Compile the FMU's ``sources/`` folder (every ``*.c`` in it, its headers beside them)
    into ``dest/binaries/PLATFORM/MODEL.so`` (``.dll``/``.dylib`` by platform) with
    :data:`CFLAGS`, the shared-library flags and ``extra_flags``; only the FMI functions are
    exported. Returns the library's path."""
    out_dir = dest / "binaries" / platform
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{model_identifier}{library_suffix(platform)}"
    lib_flags = [f for f in LIB_FLAGS if not (f == "-fPIC" and library_suffix(platform) == ".dll")]
    c_files = sorted(str(p) for p in sources.glob("*.c"))
    _compile([compiler, *CFLAGS, *lib_flags, *extra_flags, "-I", str(sources), "-o", str(out),
              *c_files, "-lm"], f"{model_identifier} for {platform}")
    return out


# --------------------------------------------------------------------------- the FMU


def _guid(parts: Sequence[bytes]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(len(p).to_bytes(8, "little"))
        h.update(p)
    d = h.hexdigest()
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


def _digest_inputs(law: CLaw, cls: Any, fmi_version: str, targets: Sequence[Target]) -> str:
    files = [Path(__file__), SHELL_DIR / "describe.c", *law_sources(law),
             *_shell_sources(fmi_version), LAW_DIR / "qc_law.h"]
    _rel, toml, schema = cls.PARAMETERS
    files.append(Path(toml))
    for obj in (cls, schema, _params):
        src = inspect.getsourcefile(obj)
        if src:
            files.append(Path(src))
    h = hashlib.sha256(f"{fmi_version}|{targets!r}|{law!r}".encode())
    for f in files:
        h.update(str(f).encode())
        h.update(Path(f).read_bytes())
    return h.hexdigest()


def build_c_unit_fmu(law_name: str, out_dir: Path | str, fmi_version: str = "2.0", *,
                     law: CLaw | None = None, targets: Sequence[Target] | None = None,
                     force: bool = False) -> Path:
    """Build ``out_dir/MODEL.fmu``: the C law ``law_name`` (a key of :data:`LAWS`, or ``law``
    for one defined elsewhere) as an FMI ``fmi_version`` ("2.0" or "3.0") co-simulation FMU.

    ``targets``: the binaries to compile (default: this machine's, :func:`native_target`).
    Skipped when the FMU exists and the digest of its inputs recorded beside it
    (``.MODEL.cunit.sha256``) is unchanged, unless ``force``. Returns the FMU's path.

    Raises
    ------
    CUnitError
        Unknown law or version, a law whose tables disagree with its Python FMU or schema
        (naming both), or a failed compile (with the compiler's messages).
    """
    if fmi_version not in PLATFORMS:
        raise CUnitError(f"FMI version {fmi_version!r}: expected one of {', '.join(PLATFORMS)}")
    if law is None:
        if law_name not in LAWS:
            raise CUnitError(f"unknown C law {law_name!r}; known: {', '.join(LAWS)}")
        law = LAWS[law_name]
    if law.model != law_name:
        raise CUnitError(f"law {law_name!r} is given as the law {law.model!r}")
    targets = list(targets) if targets is not None else [native_target(fmi_version)]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{law.model}.fmu"
    cls = _fmu_class(law)
    digest = _digest_inputs(law, cls, fmi_version, targets)
    stamp = out_dir / f".{law.model}.cunit.sha256"
    if not force and fmu.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        log.info("%s is up to date", fmu)
        return fmu
    model = collect(law, targets[0].compiler)
    model.sources = [*_shell_sources(fmi_version), *law_sources(law),
                     *([] if (LAW_DIR / "qc_law.h") in law_sources(law) else
                       [LAW_DIR / "qc_law.h"])]
    names = [p.name for p in model.sources]
    if len(set(names)) != len(names):
        raise CUnitError(f"{law.model}: two source files of the same name: {sorted(names)}")
    c_files = sorted([n for n in names if n.endswith(".c")] + [CONFIG_FILE])
    # the GUID: a digest of everything the FMU's behaviour depends on
    draft = (description_fmi2(model, "", c_files) if fmi_version == "2.0"
             else description_fmi3(model, ""))
    guid = _guid([draft, config_c(model, "").encode(), *(p.read_bytes() for p in model.sources)])
    xml = (description_fmi2(model, guid, c_files) if fmi_version == "2.0"
           else description_fmi3(model, guid))
    with tempfile.TemporaryDirectory(prefix="quadcosim_cunit_") as tmp:
        stage = Path(tmp) / "fmu"
        src = stage / "sources"
        src.mkdir(parents=True)
        for p in model.sources:
            shutil.copyfile(p, src / p.name)
        (src / CONFIG_FILE).write_text(config_c(model, guid), encoding="utf-8")
        (stage / "modelDescription.xml").write_bytes(xml)
        for t in targets:
            compile_binary(t.compiler, t.platform, t.flags, src, law.model, stage)
        if fmi_version == "3.0":  # after compiling: only C files in sources/ are compiled
            (src / "buildDescription.xml").write_bytes(build_description(model, c_files))
        part = fmu.with_suffix(".fmu.part")
        with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as z:
            for f in sorted(stage.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(stage).as_posix())
        part.replace(fmu)
    stamp.write_text(digest + "\n")
    log.info("built %s", fmu)
    return fmu


__all__ = ["LAWS", "CLaw", "CUnitError", "Model", "Target", "Variable", "build_c_unit_fmu",
           "build_description", "collect", "compile_binary", "config_c", "describe",
           "description_fmi2", "description_fmi3", "generation_tool", "law_sources",
           "native_target"]
