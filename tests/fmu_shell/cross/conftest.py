"""Fixtures of the cross-platform FMU tests: one runner (one wine prefix) and the portable
hosts, built once per session for each target that is asked for."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from cross_tools import Runner, build_host, need_target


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
