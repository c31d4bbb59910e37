"""Builder of the strict FMI 3.0 co-simulation test FMU ``QcStrict3`` (``qc_strict3.c``).

Every call the FMI 3.0 standard forbids returns fmi3Error, is logged and, with
``QC_STRICT_TRACE`` set, traced (the trace format of :mod:`fmus.qc_strict`:
``illegal_calls(path)`` lists the ILLEGAL lines).

Variables: ``u`` -> ``y = gain u + k`` (direct feedthrough), ``x`` (``x += u h`` per step,
initial exact), ``gain`` (fixed), ``k`` (tunable), a pair ``u<T>`` -> ``y<T>`` for every FMI 3.0
type but Float64 and Clock (latched at each step's end: ``2 u`` for Float32, ``u + 1`` for the
integers, ``not u``, ``"qc:" + u``, the bytes reversed), an array ``a`` Float64[3] -> ``ya = 2 a``
(latched), ``steps`` (Int32), and a direct feedthrough pair ``in<T>`` -> ``out<T> = in<T>`` for
every type of :data:`FEEDTHROUGH` (the Enumeration's type ``Mode`` has the items of
:data:`MODE`, INT64_MIN and INT64_MAX among them). A String set must be valid UTF-8.
"""

from __future__ import annotations

from pathlib import Path

from fmus import BUILD_DIR, SOURCES, build_c_fmu

SOURCE = SOURCES / "qc_strict3.c"
PAIRS = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
         "Boolean", "String", "Binary")
#: the types of the feedthrough pairs in<T> -> out<T>
FEEDTHROUGH = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
               "Int64", "UInt64", "Boolean", "String", "Binary", "Enumeration")
#: the items of the enumeration type Mode (name -> value)
MODE = {"Lowest": -2**63, "Minus": -1, "Off": 0, "On": 1, "Highest": 2**63 - 1}


def _variables() -> list[str]:
    lines = [
        '<Float64 name="time" valueReference="0" causality="independent" '
        'variability="continuous"/>',
        '<Float64 name="u" valueReference="1" causality="input" start="0"/>',
        '<Float64 name="y" valueReference="2" causality="output"/>',
        '<Float64 name="x" valueReference="3" causality="output" initial="exact" start="0"/>',
        '<Float64 name="gain" valueReference="4" causality="parameter" variability="fixed" '
        'start="1"/>',
        '<Float64 name="k" valueReference="5" causality="parameter" variability="tunable" '
        'start="0"/>',
    ]
    vr = 6
    for t in PAIRS:
        start = {"Boolean": ' start="false"', "String": "", "Binary": ""}.get(t, ' start="0"')
        child = '<Start value=""/>' if t in ("String", "Binary") else ""
        lines.append(f'<{t} name="u{t}" valueReference="{vr}" causality="input"{start}>'
                     f'{child}</{t}>')
        lines.append(f'<{t} name="y{t}" valueReference="{vr + 1}" causality="output"/>')
        vr += 2
    lines += [
        f'<Float64 name="a" valueReference="{vr}" causality="input" start="0 0 0">'
        '<Dimension start="3"/></Float64>',
        f'<Float64 name="ya" valueReference="{vr + 1}" causality="output">'
        '<Dimension start="3"/></Float64>',
        f'<Int32 name="steps" valueReference="{vr + 2}" causality="output"/>',
    ]
    vr += 3
    for t in FEEDTHROUGH:
        start = {"Boolean": ' start="false"', "String": "", "Binary": ""}.get(t, ' start="0"')
        declared = ' declaredType="Mode"' if t == "Enumeration" else ""
        child = '<Start value=""/>' if t in ("String", "Binary") else ""
        lines.append(f'<{t} name="in{t}" valueReference="{vr}"{declared} causality="input"'
                     f'{start}>{child}</{t}>')
        lines.append(f'<{t} name="out{t}" valueReference="{vr + 1}"{declared} '
                     'causality="output"/>')
        vr += 2
    return lines


#: value reference of every variable by name
VR = {line.split('name="')[1].split('"')[0]: int(line.split('valueReference="')[1].split('"')[0])
      for line in _variables()}
OUTPUTS = [n for n in VR if n.startswith(("y", "out")) or n in ("x", "steps")]


def _depends(name: str) -> str:
    """The dependencies of output ``name``: its input for a feedthrough output."""
    if name == "y":
        return str(VR["u"])
    return str(VR["in" + name[3:]]) if name.startswith("out") else ""


def model_description(guid: str) -> str:
    structure = [f'<Output valueReference="{VR[n]}" dependencies="{_depends(n)}"/>'
                 for n in OUTPUTS]
    structure += [f'<InitialUnknown valueReference="{VR[n]}" '
                  f'dependencies="{_depends(n)}"/>' for n in OUTPUTS if n != "x"]
    items = "".join(f'<Item name="{n}" value="{v}"/>' for n, v in MODE.items())
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="QcStrict3" instantiationToken="{guid}"
    description="strict FMI 3.0 co-simulation test FMU" generationTool="quadcosim tests"
    variableNamingConvention="structured">
  <CoSimulation modelIdentifier="QcStrict3" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>
  <TypeDefinitions>
    <EnumerationType name="Mode">{items}</EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError"/>
    <Category name="logCalls"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    {chr(10).join('    ' + x for x in _variables()).strip()}
  </ModelVariables>
  <ModelStructure>
    {chr(10).join('    ' + x for x in structure).strip()}
  </ModelStructure>
</fmiModelDescription>
"""


#: the instantiation token compiled into qc_strict3.c
TOKEN = "{qc-strict3}"


def build_strict3(dest: Path = BUILD_DIR) -> Path:
    """``dest/QcStrict3.fmu`` (rebuilt when the source or description changed)."""
    return build_c_fmu("QcStrict3", SOURCE, lambda _guid: model_description(TOKEN), dest,
                       flags=("-Wall", "-Wextra", "-Wno-unused-parameter"),
                       platform="x86_64-linux")
