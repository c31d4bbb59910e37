"""What the tests of the C laws share: each law's Python schema, loader, core and binding class.

``LAWS`` grows as the laws are ported; a test parametrized over it covers every ported law.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from quadcosim.controller.c import binding
from quadcosim.controller.hopper.params import load_hopper
from quadcosim.controller.params import load_raibert, load_standpd

from quadcosim import params as _params


@dataclass(frozen=True)
class LawCase:
    """One law: its loader, its Python core class, its C class and its FMU's diagnostics."""

    name: str
    load: Callable[[], Any]
    schema: type
    python_core: Callable[[Any], Any]
    c_class: type[binding.CLaw]
    diag_names: tuple[str, ...]
    command_names: tuple[str, ...]


def _standpd_core(p: Any) -> Any:
    from reference.standpd.core import StandPD

    return StandPD(p)


def _raibert_core(p: Any) -> Any:
    from reference.raibert.core import RaibertController

    return RaibertController(p)


def _hopper_core(p: Any) -> Any:
    from reference.hopper.core import Hopper

    return Hopper(p)


LAWS: dict[str, LawCase] = {
    "hopper": LawCase("hopper", load_hopper, type(load_hopper()), _hopper_core, binding.Hopper,
                      ("phase", "stance_time", "apex", "thrust"), ("vx_des", "apex_des")),
    "raibert": LawCase("raibert", load_raibert, type(load_raibert()), _raibert_core,
                       binding.RaibertController,
                       ("phase", "stance_time", "F_virtual[1]", "F_virtual[2]", "F_virtual[3]"),
                       ("vx_des", "vy_des", "yaw_des")),
    "standpd": LawCase("standpd", load_standpd, type(load_standpd()), _standpd_core,
                       binding.StandPD, (), ("vx_des", "vy_des", "yaw_des")),
}


def schema_parameters(p: Any) -> list[tuple[str, str, tuple[str, ...]]]:
    """``(FMI name, kind, choices)`` of every scalar FMU parameter of a loaded schema, in the
    order the Python FMUs declare them (fmu_shell.blocks.add_parameter_file): file order,
    vectors element by element, 1-based."""
    meta = _params.leaf_metadata(type(p))
    out = []
    for key, value in _params.flatten(p).items():
        if isinstance(value, str):
            out.append((key, "String", tuple(meta[key]["choices"] or ())))
        elif isinstance(value, tuple):
            out.extend((f"{key}[{i + 1}]", "Real", ()) for i in range(len(value)))
        else:
            kind = "Boolean" if isinstance(value, bool) else (
                "Integer" if isinstance(value, int) else "Real")
            out.append((key, kind, ()))
    return out
