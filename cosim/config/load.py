"""Reading a system description by file type: TOML (:mod:`cosim.config.system`) or an SSP
archive (:mod:`cosim.config.ssp`)."""

from __future__ import annotations

from pathlib import Path

from quadcosim.cosim.config.files import read_toml
from quadcosim.cosim.config.ssp import load_ssp
from quadcosim.cosim.config.system import SystemConfig, find_system, system_from_dict


def load_system(path: str | Path) -> SystemConfig:
    """Read a system description file: an existing path or a name in ``params/systems/``.

    Raises
    ------
    ConfigError
        For unreadable TOML, unknown keys, wrong types and bad references, naming file and key.
    """
    path = find_system(path)
    if path.suffix.lower() == ".ssp":
        return load_ssp(path)
    return system_from_dict(read_toml(path), path)
