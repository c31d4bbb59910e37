"""Builder of the strict FMI 2.0 co-simulation test FMUs ``QcStrict*`` and readers of their trace.

``qc_strict.c`` is compiled once per variant with different ``-D`` flags (each variant is its
own FMU: modelIdentifier = binary name = file stem, its own guid):

- ``QcStrict``: direct feedthrough u -> y, ui -> yi, ub -> yb, us -> ys, ue -> ye;
  canHandleVariableCommunicationStepSize="true".
- ``QcStrictDelayed``: no direct feedthrough: those outputs are latched at the end of each
  fmi2DoStep from the inputs at the start of the step (computed from the current inputs in
  initialization mode); every ModelStructure/Outputs entry has dependencies="".
- ``QcStrictFixed``: as QcStrict with canHandleVariableCommunicationStepSize="false": a step
  size other than the first one is an illegal call.

Every call the FMI 2.0 standard forbids returns fmi2Error, puts the instance in its error state
and is logged (``illegal call: ...``, category logStatusError, when logging is on). If the
environment variable ``QC_STRICT_TRACE`` names a file when fmi2Instantiate is called, each
instance appends to it (O_APPEND, one write per line, so instances and processes can share it):

- ``<instanceName> <fmi2Function> <state-before>[ <detail>]`` for every call, e.g.
  ``ctrl fmi2DoStep stepComplete t=0.01 h=0.01 noSetFMUStatePriorToCurrentPoint=1``;
- ``ILLEGAL <instanceName> <fmi2Function>: in state <state>: <rule>`` after an illegal call;
- ``ERROR <instanceName> <fmi2Function>: ...`` after a legal call the FMU cannot serve
  (a string longer than 255 bytes, out of memory);
- ``DISCARD <instanceName> fmi2DoStep: ...`` when it asks to terminate (terminate_at reached).

``illegal_calls(path)`` lists the ILLEGAL lines: a conformant master leaves it empty.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import zipfile
from pathlib import Path
from typing import NamedTuple
from xml.sax.saxutils import escape

import fmpy

from fmus import FMI_HEADERS, NoCompilerError, c_compiler

__all__ = ["NoCompilerError", "build_all", "build_strict_fmu", "calls", "illegal_calls"]

HERE = Path(__file__).parent
SOURCE = HERE / "qc_strict.c"
TRACE_ENV = "QC_STRICT_TRACE"


class Variant(NamedTuple):
    feedthrough: bool
    variable_step: bool
    variant_id: int


VARIANTS: dict[str, Variant] = {
    "QcStrict": Variant(feedthrough=True, variable_step=True, variant_id=1),
    "QcStrictDelayed": Variant(feedthrough=False, variable_step=True, variant_id=2),
    "QcStrictFixed": Variant(feedthrough=True, variable_step=False, variant_id=3),
}

#: (value reference, name, type, causality, variability, initial, start) in model order;
#: initial None = no attribute (inputs, FMI 2.0)
VARIABLES = (
    (0, "u", "Real", "input", "continuous", None, "0"),
    (1, "y", "Real", "output", "continuous", "calculated", None),
    (2, "x", "Real", "output", "continuous", "exact", "0"),
    (3, "yd", "Real", "output", "continuous", "calculated", None),
    (4, "gain", "Real", "parameter", "fixed", "exact", "1"),
    (5, "k", "Real", "parameter", "tunable", "exact", "0"),
    (6, "terminate_at", "Real", "parameter", "fixed", "exact", "-1"),
    (7, "energy", "Real", "local", "continuous", "calculated", None),
    (10, "ui", "Integer", "input", "discrete", None, "0"),
    (11, "yi", "Integer", "output", "discrete", "calculated", None),
    (12, "steps", "Integer", "output", "discrete", "exact", "0"),
    (20, "ub", "Boolean", "input", "discrete", None, "false"),
    (21, "yb", "Boolean", "output", "discrete", "calculated", None),
    (30, "us", "String", "input", "discrete", None, ""),
    (31, "ys", "String", "output", "discrete", "calculated", None),
    (32, "prefix", "String", "parameter", "fixed", "exact", "qc:"),
    (40, "ue", "Enumeration", "input", "discrete", None, "1"),
    (41, "ye", "Enumeration", "output", "discrete", "calculated", None),
)

DESCRIPTIONS = {
    "u": "input", "y": "gain*u", "x": "integral of u + k (u at each step start)",
    "yd": "u at the start of the last step", "gain": "gain of y", "k": "offset integrated in x",
    "terminate_at": "time at which the FMU asks to terminate (s, < 0: never)",
    "energy": "integral of u^2 (u at each step start): a local, recorded only on request",
    "ui": "input", "yi": "2*ui", "steps": "number of completed fmi2DoStep calls",
    "ub": "input", "yb": "not ub", "us": "input", "ys": "prefix + us", "prefix": "prefix of ys",
    "ue": "input", "ye": "ue",
}

#: output -> the variables it depends on at communication points (direct feedthrough)
FEEDTHROUGH = {"y": ("u",), "yi": ("ui",), "yb": ("ub",), "ys": ("us",), "ye": ("ue",)}
#: initial unknown -> the inputs / exact parameters it depends on in initialization mode
INITIAL_DEPENDENCIES = {"y": ("u", "gain"), "yd": ("u",), "yi": ("ui",), "yb": ("ub",),
                        "ys": ("us", "prefix"), "ye": ("ue",)}

_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}"
    description="strict FMI 2.0 co-simulation test FMU: fmi2Error for every illegal call"
    generationTool="quadcosim tests (tests/fmus/qc_strict.py)"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" needsExecutionTool="false"
      canHandleVariableCommunicationStepSize="{variable_step}" canInterpolateInputs="false"
      maxOutputDerivativeOrder="0" canRunAsynchronuously="false"
      canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true"
      providesDirectionalDerivative="false"/>
  <TypeDefinitions>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="off" value="1"/>
        <Item name="on" value="2"/>
        <Item name="auto" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="illegal calls and other errors"/>
    <Category name="logStatusDiscard" description="fmi2DoStep asks to terminate"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
{variables}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{outputs}
    </Outputs>
    <InitialUnknowns>
{initial_unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _attr(text: str) -> str:
    return escape(text, {'"': "&quot;"})


def _index() -> dict[str, int]:
    return {name: i + 1 for i, (_, name, *_rest) in enumerate(VARIABLES)}


def model_description(variant: str, guid: str) -> str:
    """The modelDescription.xml of ``variant`` with ``guid``."""
    spec = VARIANTS[variant]
    index = _index()
    rows = []
    for vr, name, vtype, causality, variability, initial, start in VARIABLES:
        attrs = (f'name="{name}" valueReference="{vr}" description="{_attr(DESCRIPTIONS[name])}" '
                 f'causality="{causality}" variability="{variability}"')
        if initial is not None:
            attrs += f' initial="{initial}"'
        type_attrs = ' declaredType="Mode"' if vtype == "Enumeration" else ""
        if start is not None:
            type_attrs += f' start="{_attr(start)}"'
        rows.append(f"    <ScalarVariable {attrs}>\n      <{vtype}{type_attrs}/>\n"
                    "    </ScalarVariable>")
    outputs = []
    for _, name, _, causality, *_rest in VARIABLES:
        if causality != "output":
            continue
        deps = FEEDTHROUGH.get(name, ()) if spec.feedthrough else ()
        outputs.append(f'      <Unknown index="{index[name]}" '
                       f'dependencies="{" ".join(str(index[d]) for d in deps)}"/>')
    initial_unknowns = [
        f'      <Unknown index="{index[name]}" '
        f'dependencies="{" ".join(str(index[d]) for d in deps)}"/>'
        for name, deps in sorted(INITIAL_DEPENDENCIES.items(), key=lambda kv: index[kv[0]])]
    return _XML.format(name=variant, guid=guid,
                       variable_step="true" if spec.variable_step else "false",
                       variables="\n".join(rows), outputs="\n".join(outputs),
                       initial_unknowns="\n".join(initial_unknowns))


def _digest(variant: str) -> str:
    h = hashlib.sha256()
    for part in (SOURCE.read_bytes(), _XML.encode(), Path(__file__).read_bytes(),
                 variant.encode()):
        h.update(hashlib.sha256(part).digest())
    return h.hexdigest()


def guid_of(digest: str) -> str:
    """A UUID-shaped guid from the build digest."""
    d = digest
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


def compile_flags(variant: str, guid: str) -> list[str]:
    """The ``-D`` flags that make ``qc_strict.c`` the FMU ``variant``."""
    spec = VARIANTS[variant]
    return [f'-DQC_GUID="{guid}"', f'-DQC_MODEL_IDENTIFIER="{variant}"',
            f"-DQC_FEEDTHROUGH={int(spec.feedthrough)}",
            f"-DQC_VARIABLE_STEP={int(spec.variable_step)}",
            f"-DQC_VARIANT_ID={spec.variant_id}"]


def build_strict_fmu(dest: Path, variant: str = "QcStrict") -> Path:
    """Build ``dest/<variant>.fmu`` unless it is up to date (stamp ``dest/.<variant>.sha256``).

    Rebuilt when ``qc_strict.c``, the XML template or this module change. Raises
    ``NoCompilerError`` without a C compiler, ``RuntimeError`` if compiling fails.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown QcStrict variant {variant!r}; one of {sorted(VARIANTS)}")
    dest = Path(dest)
    digest = _digest(variant)
    fmu = dest / f"{variant}.fmu"
    stamp = dest / f".{variant}.sha256"
    if fmu.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return fmu
    cc = c_compiler()
    dest.mkdir(parents=True, exist_ok=True)
    guid = guid_of(digest)
    with tempfile.TemporaryDirectory(dir=dest, prefix=f".{variant}-") as tmp:
        lib = Path(tmp) / f"{variant}{fmpy.sharedLibraryExtension}"
        cmd = [cc, "-std=c99", "-shared", "-fPIC", "-O2", "-Wall", "-Wextra",
               "-I", str(FMI_HEADERS), *compile_flags(variant, guid),
               "-o", str(lib), str(SOURCE), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling {variant} failed:\n{' '.join(cmd)}\n{proc.stderr}")
        tmp_fmu = Path(tmp) / fmu.name
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", model_description(variant, guid))
            z.write(lib, f"binaries/{fmpy.platform}/{lib.name}")
        os.replace(tmp_fmu, fmu)  # atomic: a concurrent session sees the old or the new FMU
    stamp.write_text(digest + "\n")
    return fmu


def build_all(dest: Path) -> dict[str, Path]:
    """All variants: ``{variant: path}``."""
    return {variant: build_strict_fmu(dest, variant) for variant in VARIANTS}


# ------------------------------------------------------------------ trace readers


class Call(NamedTuple):
    """One call line of the trace."""

    instance: str
    function: str
    state: str
    detail: str


def read_trace(path: str | os.PathLike) -> list[str]:
    """The lines of a QC_STRICT_TRACE file (without newlines); [] if it does not exist."""
    try:
        return Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        return []


def illegal_calls(path: str | os.PathLike) -> list[str]:
    """The ``ILLEGAL <instance> <function>: ...`` lines: empty for a conformant host."""
    return [line for line in read_trace(path) if line.startswith("ILLEGAL ")]


def errors(path: str | os.PathLike) -> list[str]:
    """The ILLEGAL and ERROR lines: every fmi2Error the FMU returned."""
    return [line for line in read_trace(path) if line.startswith(("ILLEGAL ", "ERROR "))]


def calls(path: str | os.PathLike, function: str | None = None,
          instance: str | None = None) -> list[Call]:
    """The call lines, optionally of one fmi2 function and/or one instance name."""
    out = []
    for line in read_trace(path):
        if line.startswith(("ILLEGAL ", "ERROR ", "DISCARD ")):
            continue
        parts = line.split(" ", 3)
        if len(parts) < 3:
            continue
        call = Call(parts[0], parts[1], parts[2], parts[3] if len(parts) > 3 else "")
        if (function is None or call.function == function) and (
                instance is None or call.instance == instance):
            out.append(call)
    return out
