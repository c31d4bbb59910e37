"""Where the project's files are: the data the package ships, and what its commands write.

Two kinds of place, kept apart so that an installed package (``pip install .``) works from any
folder and never writes into itself:

* **Shipped data** (parameters, systems, scenarios, sweeps, terrain, the C sources the FMU
  builders compile) is read from the package's own folder, :data:`PACKAGE_ROOT`: the folder
  that holds its subpackages ``cosim/``, ``plant/``, ``controller/``, ``params/``,
  ``fmu_shell/`` (``setup.py`` maps each ``quadcosim.NAME`` to the folder ``NAME``). That is
  the checkout in a development install (``pip install -e .``) and
  ``site-packages/quadcosim/`` in an installed one. Nothing is written there.
* **Working files** (FMUs in ``build/``, run folders and sweep caches in ``results/``) go under
  the working directory when the command runs, or where its ``--out`` says:
  :func:`build_dir`, :func:`default_fmu_dir`, :func:`results_dir`.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the package's own folder: the parent of cosim/, plant/, controller/, params/, fmu_shell/
PACKAGE_ROOT = Path(__file__).resolve().parent.parent
#: the same folder by its earlier name; the tests use it as the checkout (an editable install)
ROOT = PACKAGE_ROOT
#: the parameter package's folder (TOML files, systems/, scenarios/, sweeps/, terrain/)
PARAMS_DIR = PACKAGE_ROOT / "params"
#: system descriptions found by name
SYSTEMS_DIR = PARAMS_DIR / "systems"
#: scenarios found by name
SCENARIOS_DIR = PARAMS_DIR / "scenarios"
#: sweeps found by name
SWEEPS_DIR = PARAMS_DIR / "sweeps"
#: environment variable that moves the FMU folder
FMU_DIR_ENV = "QUADCOSIM_FMU_DIR"
#: FMI version -> the folder under build/ of its FMUs (the same file names in both)
FMU_FOLDERS = {"2.0": "fmu", "3.0": "fmu3"}


def build_dir() -> Path:
    """``build/`` of the working directory (FMUs, the FMU binaries' test builds)."""
    return Path.cwd() / "build"


def default_fmu_dir(fmi_version: str = "2.0") -> Path:
    """Where ``quadcosim build`` writes the FMI ``fmi_version`` FMUs: ``build/fmu`` (2.0) or
    ``build/fmu3`` (3.0) of the working directory."""
    if fmi_version not in FMU_FOLDERS:
        raise ValueError(f"FMI version {fmi_version!r}: expected one of "
                         f"{', '.join(FMU_FOLDERS)}")
    return build_dir() / FMU_FOLDERS[fmi_version]


def fmu_dir() -> Path:
    """Folder where relative FMU names are looked up: ``$QUADCOSIM_FMU_DIR`` or build/fmu of
    the working directory."""
    env = os.environ.get(FMU_DIR_ENV)
    return Path(env) if env else default_fmu_dir("2.0")


def results_dir() -> Path:
    """``results/`` of the working directory: default parent of run folders and sweeps."""
    return Path.cwd() / "results"


#: the module's earlier constants, now read from the working directory when asked for
_WORKING = {"DEFAULT_FMU_DIR": lambda: default_fmu_dir("2.0"),
            "DEFAULT_FMU3_DIR": lambda: default_fmu_dir("3.0"),
            "RESULTS_DIR": results_dir}


def __getattr__(name: str) -> Path:
    """``DEFAULT_FMU_DIR``, ``DEFAULT_FMU3_DIR``, ``RESULTS_DIR``: :func:`default_fmu_dir` and
    :func:`results_dir` at the moment of the lookup (``from ... import`` binds that value)."""
    if name in _WORKING:
        return _WORKING[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


