"""Compile our FMU binary (``fmu_shell/binary/``) for one FMU, and record its Python.

Every FMU we build carries, in ``binaries/linux64/``:

* ``MODEL.so``: the FMI 2.0 co-simulation API (``fmi2.c``; ``fmi3.c`` for FMI 3.0 FMUs, see
  :mod:`cosim.export.fmi3_description`; with ``instance.c``, the state
  machine and value copies, and ``python_start.c``, which finds or starts Python), plain C
  without Python symbols;
  it loads in any host with ``dlopen(path, RTLD_NOW | RTLD_LOCAL)``;
* ``MODEL_python.so``: the bridge to the unit's Python side (``bridge.c``), compiled against
  this interpreter's ``Python.h`` and linked without libpython: ``MODEL.so`` loads it once a
  Python runs in the process (the host's, or the one it started).

and in ``resources/python.cfg`` the interpreter the FMU was built with (:func:`python_record`):
its version, shared libpython, home, executable and site directories. A host without Python
gets that interpreter; a Python host must run that version.

Only Linux x86-64 binaries are built (the machine's C compiler); no other platform's folder is
shipped, so a host elsewhere is told by the FMU's ``binaries/`` what it lacks.
"""

from __future__ import annotations

import os
import platform
import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import fmpy

from cosim.paths import ROOT

#: the C sources of the binary
SOURCES = ROOT / "fmu_shell" / "binary"
#: FMI 2.0 headers (shipped with FMPy)
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
#: the platform folder of the binaries we build, per FMI version (FMI 3.0 names platform tuples)
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: compiled into every FMI entry-point library (the instance core, finding Python)
COMMON = (SOURCES / "instance.c", SOURCES / "python_start.c")
CFLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Wno-unused-parameter")


class BinaryError(RuntimeError):
    """The FMU binary could not be compiled here."""


def c_compiler() -> str:
    """The C compiler (``$CC``, ``cc`` or ``gcc``), or :class:`BinaryError`."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise BinaryError("no C compiler (cc or gcc on PATH, or $CC): our FMU binary is built "
                          "from C sources (apt-get install gcc)")
    return cc


def check_platform() -> None:
    """Refuse to build where the binary's folder would not be ``linux64``."""
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise BinaryError(f"FMU binaries are built for Linux x86-64 only; this is "
                          f"{sys.platform} {platform.machine()}")


def libpython() -> str:
    """The shared libpython of this interpreter ('' if it has none: a static build)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return ""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    for folder in (sysconfig.get_config_var("LIBDIR"), Path(sys.base_prefix) / "lib"):
        if folder and (Path(folder) / name).is_file():
            return str(Path(folder) / name)
    return ""


def python_record() -> str:
    """``resources/python.cfg``: the Python this FMU needs (read by ``fmi2.c``)."""
    sites = [p for p in site.getsitepackages() if Path(p).is_dir()]
    lines = [
        "# the Python this FMU was built with: a host without Python starts it, a Python",
        "# host must run this version; site: searched after the host's own packages",
        f"version={sys.version_info.major}.{sys.version_info.minor}",
        f"libpython={libpython()}",
        f"home={sys.base_prefix}",
        f"executable={sys.executable}",
        f"site={':'.join(sites)}",
    ]
    return "\n".join(lines) + "\n"


def sources_digest_files() -> list[Path]:
    """The files a build's digest must cover."""
    return [*sorted(SOURCES.glob("*.[ch]")), Path(__file__)]


def _compile(out: Path, sources: list[Path], flags: list[str], libs: tuple[str, ...] = ()) -> None:
    cmd = [c_compiler(), *CFLAGS, "-I", str(FMI_HEADERS), "-I", str(SOURCES), *flags,
           "-o", str(out), *map(str, sources), *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        names = ", ".join(p.name for p in sources)
        raise BinaryError(f"compiling {names} failed:\n{proc.stderr.strip()[-3000:]}")


#: FMI version -> the entry points of that standard
ENTRY_POINTS = {"2.0": SOURCES / "fmi2.c", "3.0": SOURCES / "fmi3.c"}


def build_binaries(model_identifier: str, guid: str, dest: Path,
                   fmi_version: str = "2.0") -> list[Path]:
    """Compile ``MODEL.so`` (FMI ``fmi_version``'s API) and ``MODEL_python.so`` into
    ``dest``; returns both paths."""
    check_platform()
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        raise BinaryError(f"no Python.h in {include}: the interpreter's development headers "
                          "are needed to build the FMU binary")
    dest.mkdir(parents=True, exist_ok=True)
    fmu_lib = dest / f"{model_identifier}.so"
    bridge = dest / f"{model_identifier}_python.so"
    quoted = guid.replace("\\", "\\\\").replace('"', '\\"')
    _compile(fmu_lib, [ENTRY_POINTS[fmi_version], *COMMON],
             [f'-DMODEL_IDENTIFIER="{model_identifier}"', f'-DFMU_GUID="{quoted}"'],
             ("-ldl", "-lpthread", "-lm"))
    _compile(bridge, [SOURCES / "bridge.c"], ["-I", include])
    return [fmu_lib, bridge]
