"""An FMU file: its model description, read and checked, and an extraction cache.

:func:`load_description` accepts FMI 2.0 and 3.0 co-simulation FMUs (an FMI 3.0 one seen
element by element, :mod:`cosim.fmi.fmi3_view`), with a message naming the unit otherwise.
:func:`open_extraction` unpacks an FMU once into the extraction cache (:mod:`cosim.cache`:
the platform's cache folder, keyed by the FMU's SHA-256, never beside the FMU file). Nothing
here loads a binary.
"""

from __future__ import annotations

import logging
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

from fmpy import extract as unzip_fmu
from fmpy import read_model_description
from quadcosim.cosim.cache import Extraction, archive_digest, extract
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.fmi.fmi3_view import element_view

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription, ScalarVariable

log = logging.getLogger(__name__)

#: variable type -> the type of the fmi2Get/fmi2Set calls that exchange it (Binary: FMI 3.0's
#: fmi3Get/SetBinary; an FMI 3.0 unit's calls are per FMI 3.0 type, see cosim.fmi.unit3)
CALL_KIND = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
             "Boolean": "Boolean", "String": "String", "Binary": "Binary"}


def start_value(v: ScalarVariable):
    """The model description's start value of ``v`` as a Python value of its type (None if
    it has none)."""
    raw = v.start
    if raw is None:
        return None
    kind = CALL_KIND.get(v.type)
    if kind == "Real":
        return float(raw)
    if kind == "Integer":
        return int(raw)
    if kind == "Boolean":
        return raw if isinstance(raw, bool) else str(raw).strip().lower() in ("true", "1")
    if kind == "Binary":  # read into bytes by cosim.fmi.fmi3_view
        return raw if isinstance(raw, bytes) else bytes.fromhex(str(raw))
    return str(raw)


def load_description(path: Path, unit: str = "?") -> ModelDescription:
    """Read and check the model description of an FMI 2.0 or 3.0 co-simulation FMU (an FMI
    3.0 one seen element by element: :func:`cosim.fmi.fmi3_view.element_view`).

    Raises
    ------
    ConfigError
        Missing file, not an FMU, not FMI 2.0 or 3.0, no co-simulation interface, or FMI 3.0
        features the master does not run.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"unit '{unit}': FMU file {path} not found"
                          + (" (build the project's FMUs with `quadcosim build`)"
                             if path.suffix == ".fmu" else ""))
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        raise ConfigError(f"unit '{unit}': {path} is not a readable FMU: {exc}") from None
    if md.fmiVersion != "2.0" and not md.fmiVersion.startswith("3."):
        raise ConfigError(f"unit '{unit}': {path} is an FMI {md.fmiVersion} FMU; the master "
                          "runs FMI 2.0 and 3.0 co-simulation FMUs")
    if md.coSimulation is None:
        what = "scheduled execution" if getattr(md, "scheduledExecution", None) else \
            "model exchange"
        raise ConfigError(f"unit '{unit}': {path} has no co-simulation interface "
                          f"({what} only)")
    if md.fmiVersion.startswith("3."):
        return element_view(md, unit)
    return md


def feedthrough_outputs(md: ModelDescription) -> tuple[list[str], list[str]]:
    """Outputs with direct feedthrough (``ModelStructure/Outputs``): those whose dependency
    list names an input, and those without a ``dependencies`` attribute, which FMI 2.0 lets
    depend on every input. Both empty for a unit without inputs."""
    inputs = {id(v) for v in md.modelVariables if v.causality == "input"}
    if not inputs:
        return [], []
    listed = [u.variable.name for u in md.outputs
              if u.dependencies is not None and any(id(d) in inputs for d in u.dependencies)]
    unlisted = [u.variable.name for u in md.outputs if u.dependencies is None]
    return listed, unlisted


def open_extraction(path: Path, sha256: str | None = None) -> Extraction:
    """The FMU unpacked in the extraction cache (:mod:`cosim.cache`), held until released:
    never beside the FMU file."""
    path = Path(path)
    sha256 = sha256 or archive_digest(path)
    extraction = extract(path, sha256, "", lambda folder: unzip_fmu(str(path),
                                                                   unzipdir=str(folder)))
    log.debug("%s is unpacked in %s", path, extraction.path)
    return extraction


def extract_cached(path: Path, sha256: str | None = None) -> Path:
    """The folder of :func:`open_extraction`, not held (the cache may evict it once no
    instance holds it)."""
    with open_extraction(path, sha256) as extraction:
        return extraction.path


def fmu_platforms(path: Path) -> tuple[list[str], str]:
    """The platform folders under ``binaries/`` of an FMU file, and the Python our binary
    records in ``resources/python.cfg``: ``"3.11 (carried in the FMU:
    resources/python/bin/python3.11)"`` for the runtime it carries, ``"3.11
    (/path/bin/python)"`` for a recording build that uses the build interpreter, ``""`` if
    none."""
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        cfg = z.read("resources/python.cfg").decode() if "resources/python.cfg" in names else ""
    platforms = sorted({n.split("/")[1] for n in names
                        if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[2]})
    entries = dict(line.split("=", 1) for line in cfg.splitlines()
                   if "=" in line and not line.startswith("#"))
    exe = entries.get("executable", "?")
    if exe != "?" and not exe.startswith("/"):  # the runtime the FMU carries
        exe = f"carried in the FMU: resources/{exe}"
    python = f"{entries['version']} ({exe})" if "version" in entries else ""
    return platforms, python
