"""The exchange engine's library as ``setup.py`` builds it into the package (cosim/native.py):
found beside engine.py, its interface checked against engine.py, refused when missing, of
another interface or built from other sources; built again from its sources with any flags
(sanitized builds) and loaded from ``QUADCOSIM_ENGINE_LIBRARY``; the results.csv formatter
(``csv_text.c``) likewise packaged and checked."""

from __future__ import annotations

import ast
import ctypes
import os
import subprocess
import sys

import pytest
from quadcosim.cosim import native
from quadcosim.cosim.master import engine
from quadcosim.cosim.paths import ROOT


def _setup_assignment(name: str):
    """A constant of setup.py, read without running it."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] \
                == [name]:
            return ast.literal_eval(node.value)
    raise AssertionError(f"setup.py has no {name}")


def test_the_packaged_library_is_beside_engine_py_and_reports_its_interface():
    lib = engine.library()
    path = native.library_path(engine.SOURCE.parent, engine.LIBRARY_STEM)
    assert lib._name == str(path)
    n = ctypes.c_size_t()
    fn = lib.qc_engine_interface
    fn.restype = ctypes.POINTER(ctypes.c_long)
    table = fn(ctypes.byref(n))
    assert [table[i] for i in range(n.value)] == engine.declared_interface()
    # API version, Op (13 members, 104 bytes), StepFlags (4), 6 operations, 2 statuses, 5 types;
    # qc_steps: RowSource (4 members, 32 bytes), Bound (4, 32), Block (25, 200), 3 phases,
    # 7 reasons
    assert n.value == 1 + 14 + 5 + 6 + 2 + 5 + 5 + 5 + 26 + 3 + 7
    assert engine.declared_interface()[:2] == [engine.API_VERSION, 104]
    assert engine.declared_interface()[33:44:5] == [32, 32, 200]


def test_setup_py_builds_it_with_the_flags_of_native_py():
    assert tuple(_setup_assignment("GCC_FLAGS")) == native.GCC_FLAGS
    lib = engine.library()
    for name in ("qc_run", "qc_engine_interface", "qc_engine_source_digest"):
        assert hasattr(lib, name)


def test_a_missing_library_is_named_with_how_to_build_it(tmp_path):
    with pytest.raises(native.NativeLibraryError) as info:
        native.library_path(tmp_path, engine.LIBRARY_STEM)
    msg = str(info.value)
    assert f"no {engine.LIBRARY_STEM}" in msg and str(tmp_path) in msg
    assert "pip install -e ." in msg


def test_a_build_from_the_sources_loads_and_one_from_other_sources_is_refused(tmp_path):
    good = engine.build_library(tmp_path / "good.so")
    assert engine.load_library(good).qc_run  # same sources, same interface

    changed_interface = tmp_path / "engine.c"  # another status code: the table differs
    changed_interface.write_text(engine.SOURCE.read_text().replace(
        "#define OUT_OF_RANGE (-3)", "#define OUT_OF_RANGE (-4)"))
    lib = native.build_library([changed_interface], tmp_path / "other.so")
    with pytest.raises(native.NativeLibraryError) as info:
        engine.load_library(lib)
    assert "reports the interface" in str(info.value) and "-4" in str(info.value)

    changed_code = tmp_path / "code" / "engine.c"  # same interface, another body
    changed_code.parent.mkdir()
    changed_code.write_text(engine.SOURCE.read_text() + "\n/* edited */\n")
    lib = native.build_library([changed_code], tmp_path / "edited.so")
    with pytest.raises(native.NativeLibraryError) as info:
        engine.load_library(lib)
    assert "was built from other sources than engine.c" in str(info.value)


def test_a_sanitized_build_is_chosen_by_the_environment(tmp_path):
    cc = os.environ.get("CC") or "cc"
    probe = subprocess.run([cc, "-fsanitize=address,undefined", "-x", "c", "-", "-o",
                            str(tmp_path / "probe")], input="int main(void){return 0;}",
                           capture_output=True, text=True)
    flags = ["-fsanitize=undefined", "-fno-sanitize-recover=undefined", "-g"] \
        if probe.returncode == 0 else ["-g"]
    lib = engine.build_library(tmp_path / "ubsan.so", flags)
    code = ("from quadcosim.cosim.master import engine; print(engine.library()._name)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, engine.LIBRARY_ENV: str(lib)}, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str(lib)


def test_the_results_formatter_is_a_packaged_library_too(tmp_path):
    from quadcosim.cosim.results import csv_text

    lib = csv_text.library()
    assert lib is not None
    assert lib._name == str(native.library_path(csv_text.SOURCE.parent, csv_text.LIBRARY_STEM))
    assert csv_text.load_library(csv_text.build_library(tmp_path / "same.so")).qc_csv_text
    edited = tmp_path / "csv_text.c"
    edited.write_text(csv_text.SOURCE.read_text() + "\n/* edited */\n")
    with pytest.raises(native.NativeLibraryError, match=r"built from other sources than "
                                                        r"csv_text\.c"):
        csv_text.load_library(native.build_library([edited], tmp_path / "edited.so"))
