"""The C sources stay clean under the strict flags every platform build uses."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

C_DIR = Path(__file__).resolve().parents[3] / "controller" / "c"
STRICT = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic",
          "-Wconversion"]


def _compiler() -> str:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    return cc


@pytest.mark.parametrize("extra", [[], ["-O0"], ["-Wshadow", "-Wstrict-prototypes",
                                                 "-Wmissing-prototypes", "-Wdouble-promotion"]])
def test_sources_compile_without_a_warning(tmp_path, extra):
    sources = sorted(str(p) for p in C_DIR.glob("*.c"))
    assert len(sources) >= 4
    res = subprocess.run([_compiler(), *STRICT, *extra, "-fPIC", "-shared", "-o",
                          str(tmp_path / "strict.so"), *sources, "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""


def test_each_header_compiles_on_its_own(tmp_path):
    for header in sorted(C_DIR.glob("*.h")):
        src = tmp_path / f"only_{header.stem}.c"
        src.write_text(f'#include "{header.name}"\nint qc_probe(void);\n'
                       "int qc_probe(void) { return 0; }\n")
        res = subprocess.run([_compiler(), *STRICT, "-I", str(C_DIR), "-c", str(src), "-o",
                              str(tmp_path / f"{header.stem}.o")], capture_output=True, text=True)
        assert res.returncode == 0, f"{header.name}: {res.stderr}"


def test_no_mutable_globals_and_no_allocation(tmp_path):
    """Every file-scope object is const, and nothing calls the allocator: in the compiled
    objects' symbol tables (objdump -t) no object lives in a writable section (.data, .bss;
    .data.rel.ro is const data that holds pointers, read-only after relocation) and no
    malloc-family function is referenced."""
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("no objdump")
    cc = _compiler()
    for src in sorted(C_DIR.glob("*.c")):
        obj = tmp_path / f"{src.stem}.o"
        subprocess.run([cc, *STRICT, "-c", str(src), "-o", str(obj)], check=True)
        out = subprocess.run([objdump, "-t", str(obj)], capture_output=True, text=True,
                             check=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) < 4 or (" O " not in line and "*UND*" not in line):
                continue
            section, name = parts[-3], parts[-1]
            assert section.split(".")[1:2] not in (["data"], ["bss"]) or \
                section.startswith(".data.rel.ro"), f"{src.name}: {name} in {section}"
            assert name not in ("malloc", "calloc", "realloc", "free"), f"{src.name}: {name}"
