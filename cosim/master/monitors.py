"""Things watched during a run: objects with ``check(t) -> dict | None`` that the master calls
after every step with its live output buffers; an event dict with ``"stop": True`` ends the run
cleanly. :class:`FallMonitor` is the robot's fall detection.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.config.system import FallConfig
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.fmi.contract_check import unit_contract

if TYPE_CHECKING:
    from quadcosim.cosim.master.core import Master

log = logging.getLogger(__name__)


class FallMonitor:
    """The body height output below ``min_height`` or the magnitude of a watched body angle
    above ``max_tilt``. Which outputs: ``[fall] height`` and ``tilts`` of the system, else the
    plant's contract's (:class:`params.contract.Contract`: ``height``, ``tilts``; docs/contract.md),
    so the monitor knows no robot.

    Parameters
    ----------
    unit : str
        The watched unit.
    values : ndarray
        Its live Real output buffer.
    height : tuple of (name, position)
        The height output and its position in ``values``.
    tilts : sequence of (name, position)
        The angle outputs and their positions.
    cfg : FallConfig
        Thresholds and whether a fall stops the run.
    """

    def __init__(self, unit: str, values: np.ndarray, height: tuple[str, int],
                 tilts: Sequence[tuple[str, int]], cfg: FallConfig,
                 labels: dict[str, str] | None = None) -> None:
        self.unit, self.values, self.cfg = unit, values, cfg
        self.height, self.tilts = height, tuple(tilts)
        self.labels = labels or {}  # FMI name -> how a message names it ("roll q[4]")
        self.fell_at: float | None = None

    def check(self, t: float) -> dict[str, Any] | None:
        if self.fell_at is not None:
            return None
        v, cfg = self.values, self.cfg
        z = v[self.height[1]]
        worst = max(self.tilts, key=lambda nt: abs(v[nt[1]]), default=None)
        tilt = abs(v[worst[1]]) if worst else 0.0
        if z >= cfg.min_height and tilt <= cfg.max_tilt:
            return None
        self.fell_at = t
        if z < cfg.min_height:
            why = f"body height {self.height[0]} = {z:.4f} m < {cfg.min_height} m"
        else:
            why = f"|{self.labels.get(worst[0], worst[0])}| = {tilt:.3f} rad > {cfg.max_tilt} rad"
        log.warning("the robot fell at t = %.4f s: %s", t, why)
        return {"time": t, "kind": "fall", "message": why, "stop": cfg.stop}

    def bounds(self) -> list[tuple[np.ndarray, int, float, float]]:
        """What :meth:`check` reports nothing within (``(buffer, index, lower, abs_upper)``:
        :meth:`cosim.master.core.Master.run`): the height at or above ``min_height``, each
        watched angle's magnitude at most ``max_tilt``; nothing after a fall."""
        if self.fell_at is not None:
            return []
        cfg = self.cfg
        return [(self.values, self.height[1], cfg.min_height, math.inf),
                *((self.values, i, -math.inf, cfg.max_tilt) for _, i in self.tilts)]

    @classmethod
    def for_master(cls, master: Master, cfg: FallConfig) -> FallMonitor | None:
        """A monitor on the plant of ``master`` (``None`` if disabled, or when neither the
        system names the outputs nor the plant meets a contract that does)."""
        if not cfg.enabled:
            return None
        unit = master.units.get(cfg.unit) if cfg.unit else master.unit_with_role("plant")
        port = master.out_ports.get(unit.name, {}).get("Real") if unit else None
        if port is None:
            log.info("fall detection off: no plant unit with Real outputs")
            return None
        robot = unit_contract(unit.md, "plant")
        height = cfg.height or (robot.height if robot else "")
        tilts = ([n.strip() for n in cfg.tilts.split(",") if n.strip()] if cfg.tilts
                 else list(robot.tilts) if robot else [])
        if not height:
            log.info("fall detection off: unit '%s' meets no robot contract (set [fall] "
                     "height and tilts in the system to watch it)", unit.name)
            return None
        missing = [n for n in (height, *tilts) if n not in port.names]
        if missing:
            raise ConfigError(f"[fall]: unit '{unit.name}' has no Real output "
                              f"{', '.join(missing)} to watch")
        labels = {n: robot.label(n) for n in tilts} if robot else {}
        return cls(unit.name, port.values, (height, port.names.index(height)),
                   [(n, port.names.index(n)) for n in tilts], cfg, labels)
