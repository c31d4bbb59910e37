"""What several sub-commands share: ``--set`` arguments applied to a system, whether to draw
progress."""

from __future__ import annotations

import sys

from quadcosim.cosim.config.files import parse_set
from quadcosim.cosim.config.system import SystemConfig


def apply_sets(system: SystemConfig, items: list[str]) -> SystemConfig:
    """Apply ``--set UNIT.NAME=VALUE`` arguments (start values or parameters) to ``system``."""
    for item in items:
        system.set_start(*parse_set(item, "--set"), "--set")
    return system


def show_progress(choice: str) -> bool:
    """``--progress auto|always|never``: auto draws only when stderr is a terminal."""
    return choice == "always" or (choice == "auto" and sys.stderr.isatty())
