"""StandPD: holds a standing pose with joint PD; the baseline that proves controllers swap.

Same interface as :class:`reference.raibert.core.RaibertController` (see
:class:`reference.base.Controller`); contact and command inputs are accepted and ignored.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from quadcosim.controller.params import StandPDParams
from quadcosim.params.contract import N_JOINTS

from reference import laws
from reference.base import as_contact, as_floats, as_state


class StandPD:
    """Joint PD towards a fixed pose: ``T = kp (q_pose - q) - kd dq``, bounded.

    Parameters
    ----------
    params : StandPDParams
        From :func:`controller.params.load_standpd`.
    """

    def __init__(self, params: StandPDParams) -> None:
        self.params = params
        g = params.gains
        self._pose = params.pose.joints
        self._kp = tuple(g.kp[j % 3] for j in range(N_JOINTS))
        self._kd = tuple(g.kd[j % 3] for j in range(N_JOINTS))
        self._limit = g.torque_limit
        self._t_prev: float | None = None

    def __reduce__(self) -> tuple:
        """Copy/pickle support that also holds when compiled with mypyc
        (:mod:`cosim.export.builder`)."""
        return (StandPD, (self.params,), self.__getstate__())

    def reset(self, t0: float, q: np.ndarray, dq: np.ndarray) -> None:
        """Start at time ``t0`` (s); ``q``, ``dq`` shape (18,) are only checked."""
        as_state(q, dq)
        self._t_prev = float(t0)

    def step(
        self,
        t: float,
        q: np.ndarray,
        dq: np.ndarray,
        contact: Sequence[bool],
        command: Sequence[float],
    ) -> np.ndarray:
        """Joint torques, shape (12,) (N m), for the sample at time ``t`` (s).

        Parameters are those of :meth:`reference.raibert.core.RaibertController.step`.
        """
        if self._t_prev is None:
            raise RuntimeError("StandPD.step() before reset()")
        t = float(t)
        if not t >= self._t_prev:
            raise RuntimeError(f"step(t={t!r}) after t={self._t_prev!r}: time must not decrease")
        self._t_prev = t
        qv, dv = as_state(q, dq)
        as_contact(contact)
        as_floats(command, 3, "command")
        return np.array([
            laws.swing_pd(self._pose[j], qv[6 + j], dv[6 + j], self._kp[j], self._kd[j],
                          self._limit)
            for j in range(N_JOINTS)
        ])
