"""Build FMUs without Python in them: a control law written in C in our generic FMI shell.

What lives where:

* ``controller/c/`` -- the laws (interface ``controller/c/qc_law.h``: parameter and state
  blocks of plain numbers, the parameter table, diagnostics, init/reset/step/check_state);
  ``controller/fmus.py`` -- the project's controller FMUs, one small table entry per law (its
  C file, parameter file and schema, ``DefaultExperiment``);
* ``fmu_shell/include/`` -- the FMI 2.0 and 3.0 declarations, written for this project from the
  standards' signatures (compile identically against the standard's own headers), and
  ``permissions.h``: which call in which state and which variable may be set when, the one
  table of all our binaries (the Python-backed one in ``fmu_shell/binary/`` uses it too);
* ``fmu_shell/cunit/`` -- the shell: ``layout.c`` (the law's tables -> FMI variables, the one
  rule), ``unit.c`` (instance, state machine, values, sampling with zero-order hold, FMU state
  image), ``fmi2.c`` / ``fmi3.c`` (the two APIs), ``describe.c`` (a build-time program
  printing the layout as JSON);
* this module -- the build: :func:`build_c_unit_fmu` compiles and runs ``describe.c`` with the
  law and completes each variable from one source:

  - the contract vectors ``q``, ``dq``, ``contact``, ``T`` and the commands: the contract module
    of the law's robot (:func:`params.contract.contracts`, chosen by the law's vector lengths;
    ``controller_io`` and ``commands``: descriptions, units, the commands' start values);
  - the diagnostics: the law's ``QcDiag`` table (unit, description);
  - the parameters: the law's parameter file (start, unit, doc) checked by its Python schema
    (``controller/params.py``, ``controller/hopper/params.py``: bounds from the schema's checks,
    the schema's errors for unknown keys and bad values), or, for a law without a schema (your
    own, ``quadcosim build-unit LAW.c``), by the law's parameter table alone (optional ``min``
    and ``max`` in the file);
  - model name and description: the law's ``QcLaw``; ``DefaultExperiment`` and author: the
    law's :class:`CLaw` entry;

  then writes ``modelDescription.xml`` (FMI 2.0 or 3.0) and ``qc_unit_config.c`` (GUID, the
  law, the start values and bounds, so the binary starts at its description's start values),
  compiles the binary from the FMU's own ``sources/`` folder (:func:`compile_binary`, one call
  per target platform) and zips everything.

The FMU ships its C sources flat in ``sources/`` (FMI 2.0: ``<SourceFiles>`` in the
description; FMI 3.0: ``sources/buildDescription.xml``), so another machine compiles it with
``cc -std=c99 -shared -fPIC sources/*.c -lm``. Its binaries need libc and libm only.

Other platforms: pass ``targets=`` (one :class:`Target` per binary: compiler, platform folder,
extra flags), e.g. ``cosim.export.toolchains.unit_targets(fmi_version)[0]``, as ``quadcosim
build`` (:mod:`cosim.export.builder`) does for every controller FMU.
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

from quadcosim.cosim.paths import ROOT

from quadcosim import params as _params

log = logging.getLogger(__name__)

#: the shell's C sources and the FMI declarations
SHELL_DIR = ROOT / "fmu_shell" / "cunit"
FMI_INCLUDE = ROOT / "fmu_shell" / "include"
#: the laws and their interface
LAW_DIR = ROOT / "controller" / "c"
#: shell files every FMU ships (from SHELL_DIR, then from FMI_INCLUDE), and the API file of
#: each FMI version
SHELL_FILES = ("unit.c", "layout.c", "unit.h", "layout.h", "unit_config.h")
INCLUDE_FILES = ("permissions.h", "qc_utf8.h")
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
    parameters : Path
        The law's parameter file (``params/*.toml`` format: ``key = { value, unit, doc }``
        per entry in ``[section]`` tables).
    schema : str, type or None
        The parameter file's Python schema (``"module:Class"`` or the class): its checks and
        errors at build time, its bounds in the description. ``None``: the law's parameter
        table alone (kinds and names), bounds from optional ``min``/``max`` entries.
    default_experiment : tuple of (str, float)
        ``DefaultExperiment`` attributes (``startTime``, ``stopTime``, ``stepSize``,
        ``tolerance``); empty: none.
    author : str
        The description's ``author`` ("" leaves it out).
    contract : params.contract.Contract or None
        The robot contract the law's vectors and commands follow; ``None``: the one of
        :func:`params.contract.contracts` with the law's vector lengths.
    """

    model: str
    source: Path
    getter: str
    parameters: Path
    schema: Any = None
    default_experiment: tuple[tuple[str, float], ...] = ()
    author: str = ""
    contract: Any = None


#: the table of the project's controller FMUs (read for :data:`LAWS`)
LAW_TABLE = ROOT / "controller" / "fmus.py"


def _project_laws() -> dict[str, CLaw]:
    from quadcosim.controller.fmus import FMU_C_LAWS  # plain data: the laws' table

    out = {}
    for entry in FMU_C_LAWS.values():
        out[entry["model"]] = CLaw(
            entry["model"], ROOT / "controller" / entry["source"], entry["getter"],
            ROOT / entry["parameters"], entry["schema"],
            tuple(entry.get("default_experiment", {}).items()), "quadcosim")
    return out


#: the project's laws, by model name (from controller/fmus.py)
LAWS: dict[str, CLaw] = _project_laws()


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
    files = [SHELL_DIR / n for n in SHELL_FILES] + [FMI_INCLUDE / n for n in INCLUDE_FILES]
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
                  "-I", str(FMI_INCLUDE), "-I", str(LAW_DIR), "-I", str(law.source.parent),
                  "-o", str(exe),
                  str(SHELL_DIR / "describe.c"), str(SHELL_DIR / "layout.c"),
                  *map(str, c_files), "-lm"],
                 f"the describe program of {law.model or law.source.name}")
        proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise CUnitError(f"{law.model or law.source.name}: {proc.stderr.strip()}")
    info = json.loads(proc.stdout)
    if law.model and info["name"] != law.model:
        raise CUnitError(f"{law.getter}() is the law {info['name']!r}, expected {law.model!r}")
    return info


#: a definition ``const QcLaw *NAME(void) {`` (the law's getter)
_GETTER = re.compile(r"^[ \t]*const[ \t]+QcLaw[ \t]*\*[ \t]*([A-Za-z_]\w*)[ \t]*\([ \t]*void"
                     r"[ \t]*\)\s*\{", re.MULTILINE)
_IDENTIFIER = re.compile(r"[A-Za-z_]\w*\Z")


def law_from_source(source: Path | str, parameters: Path | str | None = None,
                    compiler: str | None = None) -> CLaw:
    """A law of your own as a :class:`CLaw`: the C file ``source`` implementing ``qc_law.h``
    (it includes ``qc_law.h`` and files beside it only), its parameter file (default: beside
    it, the same name with ``.toml``), checked by the law's parameter table (no schema).

    The getter is the one function ``source`` defines as ``const QcLaw *NAME(void) { ... }``;
    the model name (FMU model identifier and file name) is the law's ``QcLaw.name``.

    Raises
    ------
    CUnitError
        A missing file, no or several getters, a law name that is no C identifier, or a law
        the describe program refuses (its message).
    """
    source = Path(source).resolve()
    if not source.is_file():
        raise CUnitError(f"{source}: no such file")
    params_file = (Path(parameters) if parameters is not None
                   else source.with_suffix(".toml")).resolve()
    getters = _GETTER.findall(source.read_text(encoding="utf-8"))
    if len(getters) != 1:
        raise CUnitError(f"{source}: expected one function defined as `const QcLaw *NAME(void) "
                         f"{{ ... }}` (the law's getter), found {getters or 'none'}")
    info = describe(CLaw("", source, getters[0], params_file), compiler)
    name = info["name"]
    if not _IDENTIFIER.match(name or ""):
        raise CUnitError(f"{source}: the law's name {name!r} (QcLaw.name) is the FMU's model "
                         "identifier and file name: expected a C identifier (letters, digits, _)")
    return CLaw(name, source, getters[0], params_file)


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


def _schema(law: CLaw) -> Any:
    if law.schema is None or not isinstance(law.schema, str):
        return law.schema
    module, _, name = law.schema.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise CUnitError(f"{law.model}: cannot import its parameter schema {law.schema}: "
                         f"{exc}") from exc


def _scalars(key: str, value: Any) -> list[tuple[str, Any]]:
    """``[(FMI name, value)]`` of one entry: vectors element by element, 1-based."""
    if isinstance(value, tuple | list):
        return [(f"{key}[{i}]", v) for i, v in enumerate(value, start=1)]
    return [(key, value)]


def _schema_parameters(law: CLaw, schema: Any) -> dict[str, dict[str, Any]]:
    """FMI name -> ``{value, doc, unit, kind, choices, min, max, infinite_ok}`` of every scalar
    of the law's parameter file, loaded and checked by its schema."""
    try:
        loaded = _params.load(law.parameters, schema)
    except _params.ParameterError as exc:
        raise CUnitError(f"{law.model}: {exc}") from exc
    docs = _params.docs(law.parameters)
    meta = _params.leaf_metadata(schema)
    out: dict[str, dict[str, Any]] = {}
    for key, value in _params.flatten(loaded).items():
        md = meta[key]
        lo, hi, inf_ok = _BOUNDS[md["check"]]
        for name, v in _scalars(key, value):
            out[name] = {"value": v, "doc": docs.get(key, ""), "unit": md["unit"],
                         "kind": md["kind"], "choices": tuple(md["choices"] or ()),
                         "min": lo, "max": hi, "infinite_ok": inf_ok, "check": md["check"]}
    return out


_KIND_OF_TYPE = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
_FILE_KEYS = {"value", "unit", "doc", "min", "max"}


def _file_parameters(law: CLaw, info: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The same as :func:`_schema_parameters` for a law without a schema: the parameter file
    read against the law's own parameter table (names, kinds, choices)."""
    import tomllib

    where = str(law.parameters)
    try:
        data = tomllib.loads(law.parameters.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CUnitError(f"{law.model}: no parameter file {where} (every C law needs one: "
                         "[section] key = {{ value, unit, doc }} per parameter of its table)"
                         ) from None
    except tomllib.TOMLDecodeError as exc:
        raise CUnitError(f"{where}: not TOML: {exc}") from None
    law_vars = {v["name"]: v for v in info["variables"] if v["role"] == "parameter"}
    out: dict[str, dict[str, Any]] = {}
    for section, table in data.items():
        if not isinstance(table, dict):
            raise CUnitError(f"{where}: {section} = {table!r}: expected a [{section}] table")
        for key, entry in table.items():
            full = f"{section}.{key}"
            if not isinstance(entry, dict) or "value" not in entry:
                raise CUnitError(f"{where}: {full}: expected {{ value = ..., unit = \"...\", "
                                 "doc = \"...\" }}")
            unknown = sorted(set(entry) - _FILE_KEYS)
            if unknown:
                raise CUnitError(f"{where}: {full}: unknown keys {unknown}; an entry has "
                                 f"{sorted(_FILE_KEYS)}")
            for name, v in _scalars(full, entry["value"]):
                var = law_vars.get(name)
                if var is None:
                    raise CUnitError(f"{where}: {name} is no parameter of the law {law.model} "
                                     f"({law.source.name}); its parameters: "
                                     f"{', '.join(law_vars)}")
                out[name] = _file_entry(where, name, v, entry, var)
    missing = [n for n in law_vars if n not in out]
    if missing:
        raise CUnitError(f"{where}: no value for the parameters {', '.join(missing)} of the law "
                         f"{law.model} ({law.source.name})")
    return out


def _file_entry(where: str, name: str, v: Any, entry: dict[str, Any],
                var: dict[str, Any]) -> dict[str, Any]:
    typ = var["type"]
    ok = {"Real": isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v),
          "Integer": isinstance(v, int) and not isinstance(v, bool),
          "Boolean": isinstance(v, bool),
          "String": isinstance(v, str) and v in var.get("choices", ())}[typ]
    if not ok:
        expected = {"Real": "a finite number", "Integer": "an integer",
                    "Boolean": "true or false",
                    "String": f"one of {var.get('choices', [])}"}[typ]
        raise CUnitError(f"{where}: {name} = {v!r}: expected {expected} (the law's table says "
                         f"{typ})")
    bounds = {}
    for b in ("min", "max"):
        x = entry.get(b)
        if x is not None and (typ not in ("Real", "Integer") or isinstance(x, bool)
                              or not isinstance(x, int | float)):
            raise CUnitError(f"{where}: {name}: {b} = {x!r}: expected a number (Real and "
                             "Integer parameters only)")
        bounds[b] = None if x is None else float(x)
    lo, hi = bounds["min"], bounds["max"]
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        expected = (f"within [{lo!r}, {hi!r}]" if lo is not None and hi is not None
                    else f">= {lo!r}" if lo is not None else f"<= {hi!r}")
        raise CUnitError(f"{where}: {name} = {v!r}: expected {expected} (its min/max)")
    return {"value": float(v) if typ == "Real" else v, "doc": str(entry.get("doc", "")),
            "unit": str(entry.get("unit", "")), "kind": _KIND_OF_TYPE[typ],
            "choices": tuple(var.get("choices", ())), "min": bounds["min"],
            "max": bounds["max"], "infinite_ok": False, "check": None}


def _unit(unit: str | None) -> str | None:
    return None if not unit or unit == "-" else unit


def contract_of(law: CLaw, info: dict[str, Any]) -> Any:
    """The robot contract (:class:`params.contract.Contract`) whose vector lengths the law has
    (``n_q``, ``n_contact``, ``n_torque``): ``law.contract`` if given, else one of
    :func:`params.contract.contracts`; or :class:`CUnitError` naming both."""
    from quadcosim.params.contracts import contracts

    sizes = (info["n_q"], info["n_contact"], info["n_torque"])
    known = contracts() if law.contract is None else {law.contract.name: law.contract}
    for c in known.values():
        if (c.n_q, c.n_feet, c.n_joints) == sizes:
            return c
    offered = "; ".join(f"{c.name}: q[1..{c.n_q}], contact[1..{c.n_feet}], T[1..{c.n_joints}]"
                        for c in known.values())
    raise CUnitError(f"{law.model} ({law.source.name}): q[1..{sizes[0]}], contact[1..{sizes[1]}],"
                     f" T[1..{sizes[2]}] is no robot's contract (docs/contract.md); known: "
                     f"{offered}")


def collect(law: CLaw, compiler: str | None = None) -> Model:
    """Everything the model description and the generated start values of ``law`` need: the
    shell's layout (:func:`describe`) completed from the contract module, the law's own
    tables and its parameter file (with its schema), each cross-checked against the other
    (names, kinds, sizes)."""
    info = describe(law, compiler)
    contract = contract_of(law, info)
    io = {d.name: d for d in contract.controller_io}
    commands = {d.name: d for d in contract.commands}
    schema = _schema(law)
    where = f"{law.model} (C law {law.source.name}"
    where += f" vs {schema.__name__})" if schema is not None else f", {law.parameters.name})"
    pars = (_schema_parameters(law, schema) if schema is not None
            else _file_parameters(law, info))

    for name in ("q", "dq", "contact", "T"):
        if name not in io:
            raise CUnitError(f"{law.model}: the {contract.name} contract (params/contract*.py) "
                             f"does not describe the controller's {name}")
    law_commands = [v["name"] for v in info["variables"] if v["role"] == "command"]
    unknown = [c for c in law_commands if c not in commands]
    if unknown:
        raise CUnitError(f"{law.model}: commands {unknown} are not commands of the "
                         f"{contract.name} contract, which has {list(commands)} "
                         "(docs/contract.md)")
    law_params = [v["name"] for v in info["variables"] if v["role"] == "parameter"]
    missing = [n for n in pars if n not in law_params]
    extra = [n for n in law_params if n not in pars]
    if missing or extra:
        raise CUnitError(f"{where}: parameters of the schema the law lacks: {missing or 'none'}; "
                         f"of the law the schema lacks: {extra or 'none'}")

    variables: list[Variable] = []
    for v in info["variables"]:
        name, role, typ = v["name"], v["role"], v["type"]
        var = Variable(name, typ, v["causality"], v["variability"], None)
        if role == "parameter":
            var.initial = "exact"
            md = pars[name]
            if md["kind"] is not _KIND_OF_TYPE[typ]:
                raise CUnitError(f"{where}: parameter {name} is a {typ} in the law, a "
                                 f"{md['kind'].__name__} in the schema")
            if typ == "String" and tuple(md["choices"]) != tuple(v["choices"]):
                raise CUnitError(f"{where}: parameter {name} has the choices {v['choices']} in "
                                 f"the law, {list(md['choices'])} in the schema")
            var.start, var.description, var.unit = md["value"], md["doc"], _unit(md["unit"])
            var.choices = tuple(v.get("choices", ()))
            if typ in ("Real", "Integer"):
                var.min, var.max, var.infinite_ok = md["min"], md["max"], md["infinite_ok"]
                if typ == "Integer":  # whole numbers: > 0 is >= 1
                    var.infinite_ok = False
                    if md["check"] == "positive":
                        var.min = 1.0
            if typ != "Real":
                var.unit = None
        elif role in ("q", "dq", "contact", "torque"):
            d = io["T" if role == "torque" else role]
            var.description, var.unit = d.description, _unit(d.unit) if typ == "Real" else None
            if role != "torque":
                var.start = False if typ == "Boolean" else 0.0
        elif role == "command":
            d = commands[name]
            var.description, var.unit, var.start = d.description, _unit(d.unit), float(d.start)
        else:  # diagnostic: the law's words
            var.description = v.get("description", "")
            var.unit = _unit(v.get("unit")) if typ == "Real" else None
        variables.append(var)
    groups = [(g["name"], g["first"], g["count"], g["is_array"]) for g in info["groups"]]
    known = ("startTime", "stopTime", "stepSize", "tolerance")
    bad = [k for k, _ in law.default_experiment if k not in known]
    if bad:
        raise CUnitError(f"{law.model}: default_experiment {bad}: expected keys of {known}")
    experiment = {k: repr(float(x)) for k, x in law.default_experiment}
    return Model(law, info, info["description"], law.author, experiment, variables, groups)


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
    attrs["description"] = model.description
    if model.author:
        attrs["author"] = model.author
    attrs.update({"version": _quadcosim_version(), "generationTool": generation_tool(),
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


def _digest_inputs(law: CLaw, schema: Any, fmi_version: str, targets: Sequence[Target]) -> str:
    import quadcosim.params.contract as contract
    import quadcosim.params.contract_leg2d as contract_leg2d

    files = [Path(__file__), SHELL_DIR / "describe.c", *law_sources(law),
             *_shell_sources(fmi_version), LAW_DIR / "qc_law.h", law.parameters, LAW_TABLE]
    for obj in (schema, _params, contract, contract_leg2d):
        src = inspect.getsourcefile(obj) if obj is not None else None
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
        Unknown law or version, a missing source or parameter file, a law whose tables
        disagree with its robot's contract, its parameter file or its schema (naming both),
        a parameter file the schema refuses (its message), or a failed compile (with the
        compiler's messages).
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
    for what, path in (("C file", law.source), ("parameter file", law.parameters)):
        if not Path(path).is_file():
            raise CUnitError(f"{law.model}: its {what} {path} is missing")
    digest = _digest_inputs(law, _schema(law), fmi_version, targets)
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
           "build_description", "collect", "compile_binary", "config_c", "contract_of",
           "describe", "description_fmi2", "description_fmi3", "generation_tool",
           "law_from_source", "law_sources", "native_target"]
