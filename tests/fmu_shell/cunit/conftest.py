"""Fixtures of the C-law FMU tests: the FMUs (built once per session, see cunit_support) and
their unzipped folders."""

from __future__ import annotations

from pathlib import Path

import pytest
from cunit_support import build, unzip
from quadcosim.cosim.export.c_unit import CUnitError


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
