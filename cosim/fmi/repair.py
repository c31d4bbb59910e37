"""Departures from the FMI 2.0 standard that the master tolerates, and their repair.

Some exporters write model descriptions that FMPy's validation flags although the master runs
the FMU correctly; the best known is pythonfmu, which writes no ``ModelStructure/
InitialUnknowns`` and gives Boolean variables ``variability="continuous"`` unless told
otherwise. :func:`classify` sorts FMPy's problems into those (each with what it means and its
fix) and real ones; :func:`repair_description` is the fix: every output and calculated parameter
whose ``initial`` is approx or calculated listed as an initial unknown (with no
``dependencies`` attribute: depending on everything, the safe reading), continuous
non-Real variables made discrete. :func:`repair_fmu` writes the FMU with the repaired
description; nothing else in the archive changes.
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from quadcosim.cosim.errors import ConfigError


@dataclass(frozen=True)
class Departure:
    """A problem FMPy reports that the master tolerates."""

    pattern: re.Pattern
    meaning: str


#: the departures the master tolerates
TOLERATED = (
    Departure(re.compile(r"ModelStructure/InitialUnknowns does not contain the expected set"),
              "the description does not list its initial unknowns; the master reads every "
              "output after initialization anyway"),
    Departure(re.compile(r"variability.*continuous.*(Boolean|Integer|String|Enumeration)|"
                         r"(Boolean|Integer|String|Enumeration).*variability.*continuous",
                         re.IGNORECASE | re.DOTALL),
              "a non-Real variable is declared continuous (only Reals can be); the master "
              "exchanges it at communication points, as discrete"),
)


def classify(problems: list[str]) -> tuple[list[tuple[str, str]], list[str]]:
    """(tolerated problems with their meaning, real problems) of FMPy's validation."""
    tolerated, real = [], []
    for p in problems:
        d = next((d for d in TOLERATED if d.pattern.search(p)), None)
        if d is None:
            real.append(p)
        else:
            tolerated.append((p, d.meaning))
    return tolerated, real


def _default_initial(causality: str, variability: str) -> str | None:
    if causality in ("input", "independent"):
        return None
    if causality == "parameter":
        return "exact"
    if causality == "calculatedParameter":
        return "calculated"
    return "exact" if variability == "constant" else "calculated"


def repair_description(xml: bytes) -> bytes:
    """The FMI 2.0 model description ``xml`` with the tolerated departures repaired."""
    root = ET.fromstring(xml)
    if root.get("fmiVersion") != "2.0":
        raise ConfigError(f"fmiVersion {root.get('fmiVersion')!r}: only FMI 2.0 model "
                          "descriptions are repaired")
    variables = root.find("ModelVariables")
    if variables is None:
        raise ConfigError("the model description has no ModelVariables")
    scalars = variables.findall("ScalarVariable")
    wanted = []
    for k, v in enumerate(scalars, start=1):
        kind = next((c.tag for c in v if c.tag != "Annotations"), "Real")
        causality = v.get("causality", "local")
        variability = v.get("variability", "continuous")
        if kind != "Real" and variability == "continuous":
            v.set("variability", "discrete")
            variability = "discrete"
        initial = v.get("initial") or _default_initial(causality, variability)
        if causality in ("output", "calculatedParameter") and initial in ("approx",
                                                                           "calculated"):
            wanted.append(k)
    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    unknowns = structure.find("InitialUnknowns")
    listed = set()
    if unknowns is None:
        unknowns = ET.Element("InitialUnknowns")
        # InitialUnknowns follows Outputs and Derivatives (FMI 2.0 schema order)
        structure.append(unknowns)
    else:
        listed = {int(u.get("index")) for u in unknowns.findall("Unknown")}
    for k in wanted:
        if k not in listed:
            ET.SubElement(unknowns, "Unknown", {"index": str(k)})
    if not len(unknowns):
        structure.remove(unknowns)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def repair_fmu(path: Path, out: Path) -> Path:
    """Write ``out``: the FMU ``path`` with its model description repaired."""
    path, out = Path(path), Path(out)
    try:
        with zipfile.ZipFile(path) as z:
            items = [(i, z.read(i)) for i in z.infolist()]
    except (OSError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"{path}: not a readable FMU: {exc}") from None
    names = [i.filename for i, _ in items]
    if "modelDescription.xml" not in names:
        raise ConfigError(f"{path}: no modelDescription.xml")
    part = out.with_name(out.name + ".part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        for info, data in items:
            if info.filename == "modelDescription.xml":
                data = repair_description(data)
            z.writestr(info, data)
    part.replace(out)
    return out
