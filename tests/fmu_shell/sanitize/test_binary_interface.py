"""One definition of the Python/C interface of our FMU binary: ``fmu_shell/binary/qc_interface.h``.

* ``fmu_shell/bridge_interface.py`` is what ``cosim/export/binary.py`` generates from it, and a
  build refuses a stale one; every code of the header reaches Python with its value, and
  ``fmu_shell/host.py`` uses no other;
* the record layouts the C compiler gives the header's structs are those of the Python module
  and of ``host.py``'s packing;
* at load, each side holds the other to its version: an ``fmu_shell`` of another version, an
  ``fmu_shell`` without the check, and a ``MODEL_python.so`` of another version each fail
  instantiation with one line naming both versions.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from binary_sanitize_support import driver, driver_config, run, unit_copy
from quadcosim.cosim.export import binary
from quadcosim.fmu_shell import bridge_interface as qci
from quadcosim.fmu_shell import host

HEADER = binary.INTERFACE_HEADER.read_text()


def test_generated_module_is_the_headers():
    assert binary.INTERFACE_MODULE.read_text() == binary.interface_module_text(HEADER)


def test_a_build_refuses_a_stale_module(monkeypatch, tmp_path):
    stale = tmp_path / "bridge_interface.py"
    stale.write_text(binary.INTERFACE_MODULE.read_text().replace("TYPE_REAL = 0", "TYPE_REAL = 7"))
    monkeypatch.setattr(binary, "INTERFACE_MODULE", stale)
    with pytest.raises(binary.BinaryError, match=r"python -m quadcosim.cosim.export.binary"):
        binary.build_binaries("X", "{g}", tmp_path / "out")


def test_every_code_of_the_header_reaches_python():
    defines = dict(re.findall(r"^#define QCI_([A-Z0-9_]+) (0x[0-9A-Fa-f]+|[0-9]+)\b", HEADER,
                              re.M))
    assert len(defines) > 40
    for name, value in defines.items():
        assert getattr(qci, name) == int(value, 0), name
    assert set(host.TYPE_CODES.values()) == set(range(qci.TYPE_COUNT))
    assert set(host.CAUSALITY_CODES.values()) == set(range(qci.CAUSALITY_COUNT))
    assert set(host.VARIABILITY_CODES.values()) == set(range(qci.VARIABILITY_COUNT))
    assert set(host.INITIAL_CODES.values()) == set(range(qci.INITIAL_COUNT))
    assert set(host.ELEMENT_CODES.values()) == set(range(1, qci.ELEM_COUNT))
    assert set(host.OPS) == set(range(qci.OP_COUNT))
    assert max(n for _, n in host.OPS.values()) == qci.OP_MAX_ARGS
    # host.py has no number of the interface of its own
    source = Path(host.__file__).read_text()
    assert not re.search(r"\b(0x80|SET_BY_PYTHON = \d|_CODES = \{\"\w+\": \d)", source)


def test_record_layouts_are_the_compilers(tmp_path):
    fields = {name: [f for f, _, _ in rec] for name, (_, rec) in qci.RECORDS.items()}
    lines = [f'    printf("{name} %zu", sizeof({name}));' + "".join(
        f' printf(" {f} %zu %zu", offsetof({name}, {f}), sizeof((({name} *)0)->{f}));'
        for f in fs) + ' printf("\\n");' for name, fs in fields.items()]
    src = tmp_path / "layout.c"
    src.write_text('#include <stdio.h>\n#include "qc_interface.h"\nint main(void) {\n'
                   + "\n".join(lines) + "\n    return 0;\n}\n")
    exe = tmp_path / "layout"
    subprocess.run([binary.c_compiler(), "-std=c99", "-I", str(binary.SOURCES), "-o", str(exe),
                    str(src)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        name, size, *rest = line.split()
        got = (int(size), tuple((rest[i], int(rest[i + 1]), int(rest[i + 2]))
                                for i in range(0, len(rest), 3)))
        assert got == qci.RECORDS[name], name
    assert host.SCALAR.size == qci.SCALAR_SIZE and host.GROUP.size == qci.GROUP_SIZE


def test_check_interface_names_both_versions():
    layouts = {name: (size, fields) for name, (size, fields) in qci.RECORDS.items()}
    host.check_interface(qci.VERSION, layouts)
    with pytest.raises(host.InterfaceError, match=rf"version {qci.VERSION + 1}; its fmu_shell "
                       rf"\(fmu_shell/bridge_interface.py\) version {qci.VERSION}"):
        host.check_interface(qci.VERSION + 1, layouts)
    size, fields = layouts["QciScalar"]
    moved = {**layouts, "QciScalar": (size, (("address", 8, 8), *fields[1:]))}
    with pytest.raises(host.InterfaceError, match="record QciScalar"):
        host.check_interface(qci.VERSION, moved)


# ------------------------------------------------------------------ at load, from C hosts
def _instantiate_fails(u, tmp_path) -> str:
    """The one log line of a failed fmi2Instantiate of ``u`` from a C host (a fresh process:
    the unit's own resources/quadcosim_<hex>/fmu_shell is imported)."""
    p = run([driver(), "path", u.library, u.resources, "2",
             driver_config(u, tmp_path / "cfg")], 120)
    assert p.returncode == 2, p.stdout + p.stderr
    m = re.search(r"fmi_driver: fmi2Instantiate returned 3: (.*)", p.stderr)
    assert m, p.stderr[-2000:]
    return m.group(1)


def own_package(u) -> str:
    """The unit's own package (``quadcosim_<hex>``), as ``resources/slavemodule.txt`` names
    it."""
    return (u.resources / "slavemodule.txt").read_text().strip().partition(".")[0]


def _fresh_copy(tmp_path) -> object:
    u = unit_copy("status", "2.0", "none")
    where = tmp_path / "fmu"
    shutil.copytree(u.root, where)
    return type(u)(where, u.fmi_version, u.model_identifier, u.guid)


def test_fmu_shell_of_another_version_fails_at_load(tmp_path):
    u = _fresh_copy(tmp_path)
    package = own_package(u)
    module = u.resources / package / "fmu_shell" / "bridge_interface.py"
    module.write_text(module.read_text().replace(f"VERSION = {qci.VERSION}\n", "VERSION = 99\n"))
    line = _instantiate_fails(u, tmp_path)
    assert line.startswith("fmi2Instantiate: the Python/C interface of "
                           f"resources/{package}/fmu_shell: InterfaceError:"), line
    assert f"speaks Python/C interface version {qci.VERSION}" in line and "version 99" in line


def test_fmu_shell_without_the_check_fails_at_load(tmp_path):
    u = _fresh_copy(tmp_path)
    path = u.resources / own_package(u) / "fmu_shell" / "host.py"
    path.write_text(path.read_text().replace("def check_interface(", "def _gone("))
    line = _instantiate_fails(u, tmp_path)
    assert "fmu_shell.host has no check_interface: an fmu_shell older than Python/C interface " \
           f"version 3; this binary (MODEL_python.so) speaks version {qci.VERSION}" in line


def test_bridge_of_another_version_fails_at_load(tmp_path):
    """MODEL.so of this build, MODEL_python.so built from a header of version + 1."""
    u = _fresh_copy(tmp_path)
    sources = tmp_path / "binary"
    shutil.copytree(binary.SOURCES, sources)
    header = sources / "qc_interface.h"
    header.write_text(header.read_text().replace(f"#define QCI_VERSION {qci.VERSION}\n",
                                                 f"#define QCI_VERSION {qci.VERSION + 1}\n"))
    other = tmp_path / "other"
    binary.build_binaries(u.model_identifier, u.guid, other, "2.0", source_dir=sources)
    bridge = f"{u.model_identifier}_python.so"
    shutil.copy(other / bridge, u.library.parent / bridge)
    line = _instantiate_fails(u, tmp_path)
    assert f"{bridge} speaks Python/C interface version {qci.VERSION + 1}" in line, line
    assert f"this FMU's {u.model_identifier}.so speaks version {qci.VERSION}" in line, line
