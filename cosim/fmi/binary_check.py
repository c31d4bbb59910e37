"""Whether an FMU's binary can be loaded here, told before any simulation starts.

:func:`check_binary` looks at the unpacked FMU the way the loader will and names what is wrong
in one line: no binary for this platform (with the platforms the FMU has), a binary for another
machine, a function of the standard that the binary does not export (by name), a shared library
it needs that this machine lacks (by name, from the binary's NEEDED entries). ELF binaries are
read here (:func:`read_elf`: the dynamic symbol table and the dynamic section), never run and
never handed to ``ldd``; the one load it makes (to let the system's loader resolve the NEEDED
entries) is the load the FMU gets anyway when it is instantiated.
"""

from __future__ import annotations

import ctypes
import platform
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.cosim.errors import ConfigError

#: the functions every FMI 2.0 co-simulation binary exports (FMI 2.0.x, sections 2.1 and 4.2)
FMI2_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
    "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
    "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
)
#: the FMI 3.0 functions the master calls (an FMI 3.0 binary exports every function of the
#: standard; these are the ones a missing export would break here)
FMI3_FUNCTIONS = (
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation",
    "fmi3FreeInstance", "fmi3EnterInitializationMode", "fmi3ExitInitializationMode",
    "fmi3EnterStepMode", "fmi3Terminate", "fmi3Reset", "fmi3DoStep",
    "fmi3GetFloat32", "fmi3GetFloat64", "fmi3GetInt8", "fmi3GetUInt8", "fmi3GetInt16",
    "fmi3GetUInt16", "fmi3GetInt32", "fmi3GetUInt32", "fmi3GetInt64", "fmi3GetUInt64",
    "fmi3GetBoolean", "fmi3GetString", "fmi3GetBinary",
    "fmi3SetFloat32", "fmi3SetFloat64", "fmi3SetInt8", "fmi3SetUInt8", "fmi3SetInt16",
    "fmi3SetUInt16", "fmi3SetInt32", "fmi3SetUInt32", "fmi3SetInt64", "fmi3SetUInt64",
    "fmi3SetBoolean", "fmi3SetString", "fmi3SetBinary",
    "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState", "fmi3DeserializeFMUState",
)

#: ELF e_machine of the platforms we can name
_ELF_MACHINES = {3: "x86", 62: "x86_64", 40: "arm", 183: "aarch64"}


def platform_folders(fmi_version: str) -> tuple[str, ...]:
    """The ``binaries/`` folder names of this machine, by FMI version (most specific first)."""
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64",
            "aarch64": "aarch64"}.get(machine, machine)
    system = {"linux": "linux", "win32": "windows", "darwin": "darwin"}.get(sys.platform,
                                                                             sys.platform)
    if fmi_version.startswith("3."):
        return (f"{arch}-{system}",)
    bits = "64" if sys.maxsize > 2**32 else "32"
    folder = {"linux": "linux", "windows": "win", "darwin": "darwin"}.get(system, system)
    return (f"{folder}{bits}",)


def shared_library_suffix() -> str:
    return {"win32": ".dll", "darwin": ".dylib"}.get(sys.platform, ".so")


@dataclass
class ElfInfo:
    """What the loader sees of an ELF shared object."""

    machine: str
    needed: list[str] = field(default_factory=list)
    exported: set[str] = field(default_factory=set)


def read_elf(path: Path) -> ElfInfo | None:
    """The machine, NEEDED entries and exported (defined, global, default-visibility) dynamic
    symbols of the 64-bit little-endian ELF file ``path``; ``None`` if it is no such file."""
    data = Path(path).read_bytes()
    if len(data) < 64 or data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return None
    try:
        machine, = struct.unpack_from("<H", data, 18)
        shoff, = struct.unpack_from("<Q", data, 40)
        shentsize, shnum = struct.unpack_from("<HH", data, 58)
        sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + k * shentsize)
                    for k in range(shnum)]
        info = ElfInfo(_ELF_MACHINES.get(machine, f"machine {machine}"))

        def text(table: int, offset: int) -> str:
            start = sections[table][4] + offset
            end = data.index(b"\0", start)
            return data[start:end].decode("utf-8", "replace")

        for _name, kind, _flags, _addr, offset, size, link, _info, _align, entsize in sections:
            if kind == 11 and entsize:  # SHT_DYNSYM
                for k in range(size // entsize):
                    st_name, st_info, st_other, st_shndx = struct.unpack_from(
                        "<IBBH", data, offset + k * entsize)
                    bind, visibility = st_info >> 4, st_other & 3
                    if st_shndx != 0 and bind in (1, 2) and visibility == 0:
                        info.exported.add(text(link, st_name))
            elif kind == 6 and entsize:  # SHT_DYNAMIC
                for k in range(size // entsize):
                    tag, value = struct.unpack_from("<qQ", data, offset + k * entsize)
                    if tag == 1:  # DT_NEEDED
                        info.needed.append(text(link, value))
                    elif tag == 0:
                        break
        return info
    except (struct.error, ValueError, IndexError):
        return None


def binary_path(unzip: Path, model_identifier: str, fmi_version: str) -> Path:
    """The binary the loader will open; :class:`ConfigError` naming the platforms the FMU has
    when it has none for this machine."""
    binaries = Path(unzip) / "binaries"
    have = sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []
    name = model_identifier + shared_library_suffix()
    for folder in platform_folders(fmi_version):
        candidate = binaries / folder / name
        if candidate.is_file():
            return candidate
    here = platform_folders(fmi_version)[0]
    if here in have:
        held = ", ".join(sorted(p.name for p in (binaries / here).iterdir())) or "nothing"
        raise ConfigError(f"binaries/{here}/ has no {name} (the model identifier's library; "
                          f"it holds {held})")
    has = ", ".join(have) if have else "none (a source-only FMU: compile it for this platform)"
    raise ConfigError(f"no binary for this platform ({here}): the FMU has binaries for {has}")


def check_binary(unzip: Path, model_identifier: str, fmi_version: str, unit: str,
                 fmu: Path) -> Path:
    """The binary of the unpacked FMU ``unzip`` if it can be loaded here; else
    :class:`ConfigError` in one line naming the unit, the FMU and what is missing."""
    where = f"unit '{unit}' ({Path(fmu).name})"
    try:
        path = binary_path(unzip, model_identifier, fmi_version)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    rel = path.relative_to(unzip).as_posix()
    elf = read_elf(path) if sys.platform.startswith("linux") else None
    if elf is not None:
        here = platform.machine().lower().replace("amd64", "x86_64").replace("arm64", "aarch64")
        if elf.machine != here:
            raise ConfigError(f"{where}: {rel} is a binary for {elf.machine}, this machine is "
                              f"{here}")
        wanted = FMI3_FUNCTIONS if fmi_version.startswith("3.") else FMI2_FUNCTIONS
        missing = [f for f in wanted if f not in elf.exported]
        if missing:
            more = f" (and {len(missing) - 1} more: {', '.join(missing[1:4])}" \
                   f"{', ...' if len(missing) > 4 else ''})" if len(missing) > 1 else ""
            raise ConfigError(f"{where}: the binary {rel} does not export {missing[0]}{more}; "
                              f"an FMI {fmi_version} binary exports every function of the "
                              "standard")
    try:  # the system's loader resolves the NEEDED entries (the load instantiation makes)
        ctypes.CDLL(str(path), mode=getattr(ctypes, "RTLD_LOCAL", 0))
    except OSError as exc:
        message = str(exc)
        lacking = [n for n in (elf.needed if elf else []) if n in message.split(":", 1)[0]]
        if lacking:
            raise ConfigError(f"{where}: {rel} needs the shared library {lacking[0]} (one of "
                              f"its NEEDED entries: {', '.join(elf.needed)}), which this "
                              "machine does not have") from None
        raise ConfigError(f"{where}: {rel} cannot be loaded here: {message}") from None
    return path
