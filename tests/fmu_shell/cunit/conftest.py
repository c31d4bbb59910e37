"""Fixtures of the C-law FMU tests: the FMUs (built once per session, see cunit_support) and
their unzipped folders.

The Python FMU classes the builder reads are imported here, at collection: a Python FMU run
in this process (fmpy.simulate_fmu of our StandPD, ...) puts its own shipped ``controller``
package first, and a later import of ``controller.standpd.standpd_fmu`` would look there."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
from cunit_support import build, unzip

from cosim.export.c_unit import LAWS, CUnitError

for _law in LAWS.values():
    importlib.import_module(_law.fmu_class.partition(":")[0])


@pytest.fixture(scope="session")
def cfmu():
    """``cfmu(model, fmi_version) -> Path`` of a built C-law FMU (skips without a compiler)."""
    made: dict[tuple[str, str], Path] = {}

    def get(model: str, fmi_version: str) -> Path:
        key = (model, fmi_version)
        if key not in made:
            try:
                made[key] = build(model, fmi_version)
            except CUnitError as exc:
                if "no C compiler" in str(exc):
                    pytest.skip(str(exc))
                raise
        return made[key]

    return get


@pytest.fixture(scope="session")
def cdir(cfmu, tmp_path_factory):
    """``cdir(model, fmi_version) -> Path``: the FMU unzipped (once per session)."""
    made: dict[tuple[str, str], Path] = {}

    def get(model: str, fmi_version: str) -> Path:
        key = (model, fmi_version)
        if key not in made:
            where = tmp_path_factory.mktemp(f"{model}{fmi_version[0]}")
            made[key] = unzip(cfmu(model, fmi_version), where)
        return made[key]

    return get
