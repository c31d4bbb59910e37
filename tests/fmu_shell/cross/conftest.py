"""Fixtures of the cross-platform FMU tests: one runner (one wine prefix), the portable hosts
and the C-law FMUs with every platform's binary, each built once per session."""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import fmpy
import pytest
from cross_tools import NATIVE, Runner, build_host, need, need_target
from quadcosim.cosim.export import toolchains
from quadcosim.cosim.paths import ROOT

#: where the multi-platform C-law FMUs are built
BUILD = ROOT / "build" / "test-fmu" / "cross"


@pytest.fixture(scope="session")
def runner() -> Iterator[Runner]:
    """Runs programs of every target; its wine prefix is removed at the end."""
    r = Runner()
    yield r
    r.close()


@pytest.fixture(scope="session")
def host(tmp_path_factory) -> Callable[[str, str], Path]:
    """``host(target, fmi_version)``: the portable host program of that target (built once)."""
    root = tmp_path_factory.mktemp("hosts")
    made: dict[tuple[str, str], Path] = {}

    def get(target: str, fmi_version: str) -> Path:
        if (target, fmi_version) not in made:
            t = need_target(target, run=False)
            made[target, fmi_version] = build_host(t, fmi_version, root / target)
        return made[target, fmi_version]

    return get


@pytest.fixture(scope="session")
def law_fmu(tmp_path_factory) -> Callable[[str, str], tuple[Path, object, list[str]]]:
    """``law_fmu(model, fmi_version) -> (unzipped folder, model description, skipped)``: the
    C-law FMU ``model`` (``cosim.export.c_unit``) with a binary for every target this machine
    builds (``toolchains.unit_targets``; ``skipped``: the others), built once into
    ``build/test-fmu/cross/`` (reused across sessions by c_unit's stamp)."""
    from quadcosim.cosim.export.c_unit import build_c_unit_fmu

    made: dict[tuple[str, str], tuple[Path, object, list[str]]] = {}

    def get(model: str, fmi_version: str) -> tuple[Path, object, list[str]]:
        key = (model, fmi_version)
        if key not in made:
            targets, skipped = toolchains.unit_targets(fmi_version)
            native = toolchains.target(NATIVE)
            need(bool(targets) and targets[0].platform == native.folder(fmi_version),
                 f"no native compiler ({native.missing()})")
            fmu = build_c_unit_fmu(model, BUILD / f"{model}{fmi_version[0]}", fmi_version,
                                   targets=targets)
            where = tmp_path_factory.mktemp(f"{model}{fmi_version[0]}")
            with zipfile.ZipFile(fmu) as z:
                z.extractall(where)
            made[key] = (where, fmpy.read_model_description(str(where)), skipped)
        return made[key]

    return get
