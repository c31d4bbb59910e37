"""Where the project's files are: the repository, the FMU folder, run folders, parameter data."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: the repository (the folder holding cosim/, plant/, controller/, params/)
ROOT = Path(__file__).resolve().parent.parent
#: FMUs ``quadcosim build`` writes and systems name by file name
DEFAULT_FMU_DIR = ROOT / "build" / "fmu"
#: our units as FMI 3.0 FMUs (the same file names)
DEFAULT_FMU3_DIR = ROOT / "build" / "fmu3"
#: environment variable that moves the FMU folder
FMU_DIR_ENV = "QUADCOSIM_FMU_DIR"
#: default parent of run folders
RESULTS_DIR = ROOT / "results"
#: system descriptions found by name
SYSTEMS_DIR = ROOT / "params" / "systems"
#: scenarios found by name
SCENARIOS_DIR = ROOT / "params" / "scenarios"


def fmu_dir() -> Path:
    """Folder where relative FMU names are looked up: ``$QUADCOSIM_FMU_DIR`` or build/fmu."""
    env = os.environ.get(FMU_DIR_ENV)
    return Path(env) if env else DEFAULT_FMU_DIR


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
