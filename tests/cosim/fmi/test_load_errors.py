"""An FMU that cannot load here is named in one line before any simulation starts:
missing file, no binary for this platform (with the platforms it has), a binary for another
machine, a function of the standard it does not export, a shared library it needs.

The broken FMUs are copies of our StandPD FMU with one thing changed in the archive (a folder
renamed, a byte of the binary's string table changed: the symbol or NEEDED name no longer
matches), so each shows exactly one fault."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.fmi.binary_check import FMI2_FUNCTIONS, read_elf
from quadcosim.cosim.master.core import Master


@pytest.fixture(scope="module")
def standpd(plant_fmu) -> Path:
    return load_system("stand").units["controller"].fmu


def rewrite(src: Path, dst: Path, rename: tuple[str, str] = ("", ""),
            patch: tuple[bytes, bytes] = (b"", b"")) -> Path:
    """Copy the FMU ``src`` to ``dst``: member names with ``rename[0]`` get ``rename[1]``
    instead; in the entry-point binary the bytes ``patch[0]`` become ``patch[1]``."""
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as out:
        for info in z.infolist():
            data = z.read(info)
            name = info.filename
            if rename[0] and rename[0] in name:
                name = name.replace(*rename)
            if patch[0] and name.endswith("StandPD.so"):
                assert data.count(patch[0]) >= 1
                data = data.replace(*patch)
            out.writestr(name, data)
    return dst


def check_with_controller(fmu: Path) -> None:
    system = load_system("stand")
    system.units["controller"].fmu = fmu
    with Master(system, stop_time=0.01) as master:
        master.check()


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"unit 'controller': FMU file .*nothing\.fmu not "
                                          r"found"):
        check_with_controller(tmp_path / "nothing.fmu")


def test_no_binary_for_this_platform_names_those_it_has(standpd, tmp_path):
    fmu = rewrite(standpd, tmp_path / "StandPD.fmu", rename=("binaries/linux64/",
                                                             "binaries/win64/"))
    with pytest.raises(ConfigError) as err:
        check_with_controller(fmu)
    assert str(err.value) == ("unit 'controller' (StandPD.fmu): no binary for this platform "
                              "(linux64): the FMU has binaries for win64")


def test_a_function_the_binary_does_not_export_is_named(standpd, tmp_path):
    fmu = rewrite(standpd, tmp_path / "StandPD.fmu",
                  patch=(b"fmi2DeSerializeFMUstate\0", b"fmi2DeSerializeFMUstatX\0"))
    with pytest.raises(ConfigError) as err:
        check_with_controller(fmu)
    assert str(err.value) == ("unit 'controller' (StandPD.fmu): the binary "
                              "binaries/linux64/StandPD.so does not export "
                              "fmi2DeSerializeFMUstate; an FMI 2.0 binary exports every "
                              "function of the standard")


def test_a_missing_shared_library_is_named_from_the_needed_entries(standpd, tmp_path):
    fmu = rewrite(standpd, tmp_path / "StandPD.fmu", patch=(b"libm.so.6\0", b"libQ.so.6\0"))
    with pytest.raises(ConfigError) as err:
        check_with_controller(fmu)
    assert str(err.value) == ("unit 'controller' (StandPD.fmu): binaries/linux64/StandPD.so "
                              "needs the shared library libQ.so.6 (one of its NEEDED entries: "
                              "libQ.so.6, libc.so.6), which this machine does not have")


def test_the_elf_reader_sees_what_the_loader_sees(standpd, tmp_path):
    with zipfile.ZipFile(standpd) as z:
        z.extract("binaries/linux64/StandPD.so", tmp_path)
    info = read_elf(tmp_path / "binaries/linux64/StandPD.so")
    assert info.machine == "x86_64"
    assert set(info.needed) == {"libm.so.6", "libc.so.6"}
    assert set(FMI2_FUNCTIONS) <= info.exported
    assert not any(name.startswith(("inst_", "bridge_")) for name in info.exported)
    assert read_elf(standpd) is None  # a zip archive is no ELF file
