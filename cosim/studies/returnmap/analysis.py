"""The analysis ``quadcosim eig`` runs (:func:`analyze`): settle, Jacobian with a step-size
study, full-state modes, linearization check.

Jacobian
    Central differences with ``h_j = eps * STATE_SCALES[j]``, 12 short runs per ``eps``; the
    step-size study repeats that for several ``eps`` and keeps the one whose Jacobian agrees
    best with its neighbours (:func:`~.numerics.choose_step`).

Full-state modes
    The six states are not the whole state: the height, the yaw, the legs and the controller's
    memory (stance-time estimate, velocity integrals) also carry a perturbation from one stride
    to the next, so ``A^k`` is not the k-stride map. The 12 runs at the chosen step are
    continued for ``markov_strides`` strides; their central differences are the Markov
    parameters ``Y_k = d x_k / d delta0`` (``Y_1 = A``), and ERA (:func:`~.numerics.era`) fits
    a linear model to them whose eigenvalues are the modes of the full map the six states see.

Linearization check
    A perturbation ``delta0`` (``amplitude * STATE_SCALES`` along ``check_direction``, for each
    of ``check_amplitudes``, by default the chosen ``eps``) is run for ``check_strides``
    strides; its deviation from the reference at every other apex, ``d_k``, is compared with
    ``A^k delta0`` and with the ERA prediction: the decay of ``|d_k|`` against the predicted
    decay (norms in scaled units).
"""

from __future__ import annotations

import logging
import time as _time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.studies.returnmap.apex import (
    PLANT_OUTPUTS,
    STATE_NAMES,
    STATE_SCALES,
    STATE_UNITS,
)
from quadcosim.cosim.studies.returnmap.driver import ReturnMap
from quadcosim.cosim.studies.returnmap.errors import NoPeriodicOrbitError
from quadcosim.cosim.studies.returnmap.numerics import (
    Realization,
    StudyRow,
    central_jacobian,
    choose_step,
    era,
    predict_powers,
    sorted_eigenvalues,
    step_study,
)
from quadcosim.cosim.studies.returnmap.options import ReturnMapOptions

log = logging.getLogger(__name__)

#: the trot counts as periodic when the apex state returns within this (scaled units)
PERIODIC_TOLERANCE = 0.05
#: the linearization check passes below this relative error of the predicted decay
CHECK_TOLERANCE = 0.10


@dataclass
class LinearizationCheck:
    """Simulated against predicted deviations over the strides of the check.

    Attributes
    ----------
    amplitude : float
        Size of the perturbation in units of STATE_SCALES.
    delta0 : ndarray, shape (6,)
        The perturbation (map state units).
    simulated : ndarray, shape (k, 6)
        Deviation from the unperturbed reference at strides 1..k.
    predicted : ndarray, shape (k, 6)
        ``A^k delta0`` with the 6x6 Jacobian (the thesis's model).
    predicted_full : ndarray, shape (k, 6) or None
        The ERA realization's prediction (full-state modes seen by the six states).
    """

    amplitude: float
    delta0: np.ndarray
    simulated: np.ndarray
    predicted: np.ndarray
    predicted_full: np.ndarray | None = None

    @staticmethod
    def norms(x: np.ndarray) -> np.ndarray:
        """Norm of each row of ``x`` in scaled units (state / STATE_SCALES)."""
        return np.linalg.norm(x / STATE_SCALES, axis=1)

    @property
    def norm_simulated(self) -> np.ndarray:
        """``|d_k|`` in scaled units, shape (k,)."""
        return self.norms(self.simulated)

    def decay_error(self, full: bool = False) -> np.ndarray:
        """``| |d_k| - |pred_k| | / |d_k|``: the error of the predicted decay, shape (k,)."""
        pred = self.predicted_full if full else self.predicted
        ns = self.norm_simulated
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(ns - self.norms(pred)) / ns

    def vector_error(self, full: bool = False) -> np.ndarray:
        """``|d_k - pred_k| / |d_k|``, shape (k,)."""
        pred = self.predicted_full if full else self.predicted
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.norms(self.simulated - pred) / self.norm_simulated

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "amplitude": self.amplitude, "delta0": self.delta0.tolist(),
            "simulated": self.simulated.tolist(), "predicted": self.predicted.tolist(),
            "norm_simulated": self.norm_simulated.tolist(),
            "norm_predicted": self.norms(self.predicted).tolist(),
            "decay_error": self.decay_error().tolist(),
            "vector_error": self.vector_error().tolist(),
            "max_decay_error": float(np.max(self.decay_error())),
            "passed": bool(np.max(self.decay_error()) < CHECK_TOLERANCE),
        }
        if self.predicted_full is not None:
            out.update({
                "predicted_full": self.predicted_full.tolist(),
                "norm_predicted_full": self.norms(self.predicted_full).tolist(),
                "decay_error_full": self.decay_error(True).tolist(),
                "vector_error_full": self.vector_error(True).tolist(),
                "max_decay_error_full": float(np.max(self.decay_error(True))),
                "passed_full": bool(np.max(self.decay_error(True)) < CHECK_TOLERANCE),
            })
        return out


@dataclass
class ReturnMapResult:
    """Everything :func:`analyze` found (``status`` ``"ok"`` or ``"no_orbit"``)."""

    status: str
    reason: str = ""
    apex_time: float | None = None
    apex_height: float | None = None
    fixed_point: np.ndarray | None = None
    stride_period: float | None = None
    periodicity_residual: np.ndarray | None = None  # F(x*) - x*, state units
    study: list[StudyRow] = field(default_factory=list)
    eps: float | None = None
    jacobian: np.ndarray | None = None
    eigenvalues: np.ndarray | None = None
    spectral_radius: float | None = None
    markov: np.ndarray | None = None
    realization: Realization | None = None
    checks: list[LinearizationCheck] = field(default_factory=list)
    runs: int = 0
    sim_time: float = 0.0
    wall_time: float = 0.0
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def periodic(self) -> bool:
        """Whether the settled trot repeats within :data:`PERIODIC_TOLERANCE` (scaled)."""
        r = self.periodicity_residual
        return r is not None and float(np.max(np.abs(r / STATE_SCALES))) < PERIODIC_TOLERANCE

    @property
    def spectral_radius_full(self) -> float | None:
        """Spectral radius of the ERA realization (``None`` without Markov runs)."""
        r = self.realization
        return None if r is None else float(np.max(np.abs(r.eigenvalues)))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data (complex numbers as ``[re, im]``)."""

        def arr(x):
            return None if x is None else np.asarray(x).tolist()

        def cplx(ev):
            return None if ev is None else [[float(z.real), float(z.imag)] for z in ev]

        rz = self.realization
        return {
            "status": self.status, "reason": self.reason, "states": list(STATE_NAMES),
            "units": list(STATE_UNITS), "scales": STATE_SCALES.tolist(),
            "frame": "velocities in the heading frame (world rotated by the yaw); rates are "
                     f"Euler-angle rates {PLANT_OUTPUTS['roll_rate']}, "
                     f"{PLANT_OUTPUTS['pitch_rate']}",
            "apex_time": self.apex_time, "apex_height": self.apex_height,
            "fixed_point": arr(self.fixed_point), "stride_period": self.stride_period,
            "periodicity_residual": arr(self.periodicity_residual),
            "periodic": self.periodic if self.status == "ok" else None,
            "eps": self.eps, "jacobian": arr(self.jacobian),
            "eigenvalues": cplx(self.eigenvalues),
            "eigenvalue_moduli": (None if self.eigenvalues is None
                                  else np.abs(self.eigenvalues).tolist()),
            "spectral_radius": self.spectral_radius,
            "study": [{"eps": r.eps, "spectral_radius": r.spectral_radius, "change": r.change,
                       "error": r.error, "chosen": r.eps == self.eps} for r in self.study],
            "full": None if rz is None else {
                "eigenvalues": cplx(rz.eigenvalues),
                "eigenvalue_moduli": np.abs(rz.eigenvalues).tolist(),
                "spectral_radius": self.spectral_radius_full, "order": rz.order,
                "hankel_singular_values": rz.hankel_sv.tolist(),
                "markov_strides": len(self.markov)},
            "checks": [c.to_dict() for c in self.checks],
            "runs": self.runs, "sim_time": self.sim_time, "wall_time": self.wall_time,
            "options": self.options,
        }


def analyze(system: SystemConfig, options: ReturnMapOptions | None = None) -> ReturnMapResult:
    """Settle, linearize the return map and check the linearization (see the module docs).

    Parameters
    ----------
    system : SystemConfig
        The system, with any gain overrides already set as start values.
    options : ReturnMapOptions, optional

    Returns
    -------
    ReturnMapResult
        ``status == "no_orbit"`` (with ``reason``) when there is no periodic trot: the robot
        fell or stopped hopping before or while the map was evaluated.

    Raises
    ------
    ConfigError, ReturnMapError
        For a system the map cannot be evaluated on (missing outputs or kick inputs).
    """
    opts = options or ReturnMapOptions()
    wall = _time.perf_counter()
    result = ReturnMapResult(status="ok", options=opts.to_dict())
    with ReturnMap(system, opts) as rm:
        try:
            apex = rm.settle()
            result.apex_time, result.apex_height = apex.time, apex.height
            result.fixed_point = apex.state
            first = rm.reference[0]
            result.stride_period = first.time - apex.time
            result.periodicity_residual = first.state - apex.state
            result.study = step_study(rm.evaluate, opts.eps)
            chosen = result.study[choose_step(result.study)]
            result.eps, result.jacobian = chosen.eps, chosen.jacobian
            result.eigenvalues = sorted_eigenvalues(chosen.jacobian)
            result.spectral_radius = chosen.spectral_radius
            k = opts.markov_strides
            if k >= 2:
                result.markov = central_jacobian(
                    lambda d: np.array([a.state for a in rm.trajectory(d, k)]),
                    chosen.eps * STATE_SCALES)
                result.realization = era(result.markov, tolerance=opts.era_tolerance)
            d = np.asarray(opts.check_direction, dtype=float)
            amplitudes = opts.check_amplitudes or (chosen.eps,)
            for amp in amplitudes if opts.check_strides else ():
                delta0 = amp * STATE_SCALES * d / np.linalg.norm(d)
                n = opts.check_strides
                pert = rm.trajectory(delta0, n)
                sim = np.array([p.state - r.state for p, r in zip(pert, rm.reference[:n],
                                                                   strict=True)])
                full = (result.realization.predict(delta0, n)
                        if result.realization is not None else None)
                result.checks.append(LinearizationCheck(
                    amp, delta0, sim, predict_powers(result.jacobian, delta0, n), full))
        except NoPeriodicOrbitError as exc:
            result.status, result.reason = "no_orbit", str(exc)
            log.info("no return map: %s", exc)
        result.runs, result.sim_time = rm.runs, rm.sim_time
    result.wall_time = _time.perf_counter() - wall
    return result
