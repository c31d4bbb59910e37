"""The FMI 3.0 model description of one of our units, from its FMI 2.0 one.

Our units are the same Python objects behind both standards; only the spelling differs. The
FMI 2.0 scalars ``q[1]``..``q[18]`` (consecutive, of one type, causality, variability and
initial) become the FMI 3.0 array ``q`` (``<Float64 name="q"><Dimension start="18"/>``),
every other scalar a variable of its own: the rule is
:func:`fmu_shell.host.array_groups`, which the binary (``fmu_shell/binary/fmi3.c``) applies to
the unit's variables at run time to map value references, so both agree by construction.

* value references: the FMI 3.0 variables in order (0, 1, ...), then the independent variable
  ``time``;
* types: Real -> Float64, Integer -> Int64, Boolean -> Boolean, String -> String; start values
  of arrays as space-separated lists; units declared in ``UnitDefinitions``;
* ``ModelStructure``: every output with its dependencies (on value references) and as an
  initial unknown where its initial is calculated;
* ``CoSimulation``: the capabilities our binary has (FMU state and its serialization where the
  unit supports them, variable step size, no event mode, no intermediate update).
"""

from __future__ import annotations

from xml.etree import ElementTree as ET

from quadcosim.fmu_shell.host import (
    CAUSALITY_CODES,
    INITIAL_CODES,
    TYPE_CODES,
    VARIABILITY_CODES,
    array_groups,
    default_initial,
)

#: FMI 2.0 type element -> FMI 3.0 variable element
TYPES = {"Real": "Float64", "Integer": "Int64", "Boolean": "Boolean", "String": "String"}
#: CoSimulation attributes carried over from FMI 2.0 (FMI 3.0 spells "State")
_CAPABILITIES = {"canHandleVariableCommunicationStepSize":
                 "canHandleVariableCommunicationStepSize",
                 "canGetAndSetFMUstate": "canGetAndSetFMUState",
                 "canSerializeFMUstate": "canSerializeFMUState",
                 "needsExecutionTool": "needsExecutionTool",
                 "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess"}


def _scalar(v: ET.Element) -> dict:
    """Name, type, causality, variability, initial and typed element of a ScalarVariable."""
    typed = next(iter(v))
    causality = v.get("causality", "local")
    variability = v.get("variability", "continuous")
    return {"name": v.get("name"), "type": typed.tag, "causality": causality,
            "variability": variability,
            "initial": v.get("initial") or default_initial(causality, variability),
            "explicit_initial": v.get("initial") is not None,
            "typed": typed, "description": v.get("description")}


def _start_text(kind: str, value: str) -> str:
    if kind == "Boolean":
        return "true" if value.strip().lower() in ("true", "1") else "false"
    return value


def fmi3_description(fmi2_xml: bytes) -> bytes:
    """The FMI 3.0 ``modelDescription.xml`` of the unit whose FMI 2.0 one is ``fmi2_xml``."""
    src = ET.fromstring(fmi2_xml)
    scalars = [_scalar(v) for v in src.find("ModelVariables").findall("ScalarVariable")]
    keys = [(TYPE_CODES[s["type"]], CAUSALITY_CODES[s["causality"]],
             VARIABILITY_CODES[s["variability"]], INITIAL_CODES[s["initial"]]) for s in scalars]
    groups = array_groups([s["name"] for s in scalars], keys)
    group_of = {}
    for vr, (_, first, count, _) in enumerate(groups):
        for k in range(first, first + count):
            group_of[k] = vr

    attrs = {"fmiVersion": "3.0", "modelName": src.get("modelName"),
             "instantiationToken": src.get("guid")}
    for key in ("description", "author", "version", "copyright", "license", "generationTool",
                "generationDateAndTime"):
        if src.get(key):
            attrs[key] = src.get(key)
    attrs["variableNamingConvention"] = "structured"
    root = ET.Element("fmiModelDescription", attrs)

    cs2 = src.find("CoSimulation")
    cs = ET.SubElement(root, "CoSimulation", {"modelIdentifier": cs2.get("modelIdentifier")})
    for old, new in _CAPABILITIES.items():
        if cs2.get(old) is not None:
            cs.set(new, cs2.get(old))
    for flag in ("hasEventMode", "providesIntermediateUpdate",
                 "canReturnEarlyAfterIntermediateUpdate", "providesDirectionalDerivatives",
                 "providesAdjointDerivatives", "providesPerElementDependencies"):
        cs.set(flag, "false")

    units = sorted({s["typed"].get("unit") for s in scalars if s["typed"].get("unit")})
    if units:
        defs = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(defs, "Unit", {"name": u})
    categories = src.find("LogCategories")
    if categories is not None:
        out = ET.SubElement(root, "LogCategories")
        for c in categories:
            ET.SubElement(out, "Category", dict(c.attrib))
    if src.find("DefaultExperiment") is not None:
        ET.SubElement(root, "DefaultExperiment", dict(src.find("DefaultExperiment").attrib))

    variables = ET.SubElement(root, "ModelVariables")
    for vr, (name, first, count, is_array) in enumerate(groups):
        head = scalars[first]
        kind = TYPES[head["type"]]
        el = ET.SubElement(variables, kind, {"name": name, "valueReference": str(vr)})
        if head["description"]:
            el.set("description", head["description"])
        if head["causality"] != "local":
            el.set("causality", head["causality"])
        if head["variability"] != ("discrete" if kind in ("Boolean", "Int64", "String")
                                   else "continuous"):
            el.set("variability", head["variability"])
        if head["typed"].get("unit"):
            el.set("unit", head["typed"].get("unit"))
        if head["explicit_initial"]:
            el.set("initial", head["initial"])
        starts = [scalars[k]["typed"].get("start") for k in range(first, first + count)]
        if all(x is not None for x in starts):
            if kind == "String":
                for x in starts:
                    ET.SubElement(el, "Start", {"value": x})
            else:
                el.set("start", " ".join(_start_text(head["type"], x) for x in starts))
        if is_array:
            ET.SubElement(el, "Dimension", {"start": str(count)})
    ET.SubElement(variables, "Float64", {"name": "time", "valueReference": str(len(groups)),
                                         "causality": "independent",
                                         "variability": "continuous",
                                         "description": "simulation time"})

    structure = ET.SubElement(root, "ModelStructure")
    deps: dict[int, set[int]] = {}
    src_structure = src.find("ModelStructure")
    outputs = src_structure.find("Outputs") if src_structure is not None else None
    for u in (outputs if outputs is not None else []):
        k = int(u.get("index")) - 1
        on = {group_of[int(d) - 1] for d in (u.get("dependencies") or "").split()}
        deps.setdefault(group_of[k], set()).update(on)
    outputs_vr = [vr for vr, (_, first, _, _) in enumerate(groups)
                  if scalars[first]["causality"] == "output"]
    for vr in outputs_vr:
        ET.SubElement(structure, "Output", {"valueReference": str(vr), "dependencies": " ".join(
            str(d) for d in sorted(deps.get(vr, ())))})
    for vr in outputs_vr:
        if scalars[groups[vr][1]]["initial"] == "calculated":
            ET.SubElement(structure, "InitialUnknown", {"valueReference": str(vr),
                                                        "dependencies": " ".join(
                str(d) for d in sorted(deps.get(vr, ())))})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
