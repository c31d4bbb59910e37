"""What the C-law FMU tests share: building the FMUs once (into ``build/test-fmu/cunit*``,
reused across sessions by the builder's digest stamps), loading them with FMPy with a logger
that keeps every message, and a parser of ELF dynamic sections (NEEDED entries, exported
symbols) so no test runs ldd on a binary."""

from __future__ import annotations

import os
import struct
import zipfile
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2OK
from fmpy.fmi3 import FMU3Slave
from quadcosim.cosim.export.c_unit import PLATFORMS, Target, build_c_unit_fmu, c_compiler
from quadcosim.cosim.paths import ROOT

HERE = Path(__file__).parent
#: what the Python controller FMUs gave (record_python_fmus.py, ran at 7c46d49)
DATA = HERE / "data"
#: the FMUs of these tests, per FMI version
BUILD = {"2.0": ROOT / "build" / "test-fmu" / "cunit2",
         "3.0": ROOT / "build" / "test-fmu" / "cunit3"}


#: compiler flags added to the FMUs' binaries (the sanitized run of these tests:
#: tests/fmu_shell/sanitize/test_c_units_sanitized.py); they go into a folder of their own
SANITIZE_ENV = "QUADCOSIM_CUNIT_SANITIZE"


def build(model: str, fmi_version: str) -> Path:
    """The C-law FMU of ``model`` (a law of ``controller/fmus.py`` or the test law
    ``QcTestLaw``); with ``$QUADCOSIM_CUNIT_SANITIZE`` its binary compiled with those flags."""
    flags = tuple(os.environ.get(SANITIZE_ENV, "").split())
    dest, targets = BUILD[fmi_version], None
    if flags:
        dest = dest.with_name(f"{dest.name}-sanitized")
        targets = [Target(c_compiler(), PLATFORMS[fmi_version], flags)]
    law = None
    if model == "QcTestLaw":
        import qc_test_law

        law = qc_test_law.LAW
    return build_c_unit_fmu(model, dest, fmi_version, law=law, targets=targets)


def unzip(fmu: Path, where: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


def status(fn, *args) -> int:
    """The status of an FMPy call (FMPy raises for Discard, Error and Fatal)."""
    try:
        fn(*args)
    except FMICallException as e:
        return e.status
    return fmi2OK


class Logged2:
    """An instantiated FMU2Slave of an unzipped FMU; ``log``: (status, category, message)
    with the FMU's doubled '%' undone (an FMI 2.0 message is a printf format)."""

    def __init__(self, unzipdir: Path, name: str = "qc", logging: bool = True) -> None:
        self.md = read_model_description(str(unzipdir))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []

        def logger(env, instance, st, category, message):
            self.log.append((st, category.decode(), message.decode().replace("%%", "%")))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.log if s >= 3]

    def free(self) -> None:
        self.fmu.freeInstance()  # the library stays: other instances may use it


class Logged3:
    """An instantiated FMU3Slave of an unzipped FMU with a log as :class:`Logged2`'s."""

    def __init__(self, unzipdir: Path, name: str = "qc", logging: bool = True) -> None:
        self.md = read_model_description(str(unzipdir))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []

        def log_message(env, st, category, message):
            self.log.append((st, category.decode(), message.decode()))

        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=logging, logMessage=log_message)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.log if s >= 3]

    def free(self) -> None:
        self.fmu.freeInstance()  # the library stays: other instances may use it


# ----------------------------------------------------------------------------- ELF


def elf_dynamic(path: Path) -> tuple[list[str], list[str]]:
    """``(NEEDED entries, defined global symbols with default visibility)`` of an ELF64
    little-endian shared library, read from its section headers (.dynamic, .dynsym)."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ValueError(f"{path}: not a 64-bit little-endian ELF file")
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]

    def string(table: int, offset: int) -> str:
        start = sections[table][4] + offset
        return data[start:data.index(b"\0", start)].decode()

    needed, exported = [], []
    for _name, kind, _flags, _addr, off, size, link, _info, _align, entsize in sections:
        if kind == 6:  # SHT_DYNAMIC
            for k in range(size // 16):
                tag, val = struct.unpack_from("<qQ", data, off + 16 * k)
                if tag == 1:  # DT_NEEDED
                    needed.append(string(link, val))
        elif kind == 11:  # SHT_DYNSYM
            for k in range(1, size // entsize):
                st_name, st_info, st_other, st_shndx = struct.unpack_from("<IBBH", data,
                                                                          off + entsize * k)
                binding, visibility = st_info >> 4, st_other & 3
                if st_shndx != 0 and binding in (1, 2) and visibility == 0:
                    exported.append(string(link, st_name))
    return needed, exported
