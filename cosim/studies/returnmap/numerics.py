"""Numerics of the linearization: central differences, the step-size choice, eigensystem
realization (ERA) and linear predictions.

Nothing here runs a simulation: the map is a function ``F(delta)``; steps and fits are in
units of per-input scales (by default the map state's, :data:`~.apex.STATE_SCALES`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from quadcosim.cosim.studies.returnmap.apex import STATE_SCALES
from quadcosim.cosim.studies.returnmap.errors import NoPeriodicOrbitError

#: Hankel singular values below this fraction of the largest are noise (ERA order)
ERA_TOLERANCE = 1e-2


def central_jacobian(fun: Callable[[np.ndarray], np.ndarray], steps: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at 0.

    Parameters
    ----------
    fun : callable
        ``fun(delta) -> ndarray, shape (m,)`` for ``delta`` of shape (n,).
    steps : ndarray, shape (n,)
        Step of each input.

    Returns
    -------
    ndarray, shape (..., n)
        ``A[..., j] = (fun(+h_j e_j) - fun(-h_j e_j)) / (2 h_j)``; ``fun`` may return an
        array of any shape (e.g. (k, m) for the Markov parameters of k strides).
    """
    steps = np.asarray(steps, dtype=float)
    cols = []
    for j, hj in enumerate(steps):
        e = np.zeros(len(steps))
        e[j] = hj
        cols.append((np.asarray(fun(e)) - np.asarray(fun(-e))) / (2.0 * hj))
    return np.stack(cols, axis=-1)


def spectral_radius(a: np.ndarray) -> float:
    """Largest eigenvalue modulus of a square matrix."""
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def sorted_eigenvalues(a: np.ndarray) -> np.ndarray:
    """Eigenvalues of a square matrix, largest modulus first (then positive imaginary part)."""
    ev = np.linalg.eigvals(a)
    return ev[np.lexsort((-ev.imag, -np.abs(ev)))]


# ------------------------------------------------------------------------------ step size
@dataclass
class StudyRow:
    """The Jacobian at one relative step ``eps``."""

    eps: float
    jacobian: np.ndarray | None
    spectral_radius: float | None
    change: float | None = None  # relative difference to the next smaller eps (Frobenius)
    error: str | None = None  # why no Jacobian (a perturbed run fell, ...)


def step_study(fun: Callable[[np.ndarray], np.ndarray], eps: Sequence[float],
               scales: np.ndarray = STATE_SCALES) -> list[StudyRow]:
    """Jacobians for each relative step in ``eps`` (largest first) and how they agree.

    Input ``j`` is stepped by ``eps * scales[j]``. Too large a step sees the nonlinearity,
    too small a step sees the fixed-step discretization of contact events, which is not
    differentiable; :func:`choose_step` picks between them. A step whose evaluations fail
    (:class:`NoPeriodicOrbitError`) gives a row with ``error``.
    """
    rows: list[StudyRow] = []
    for e in sorted(eps, reverse=True):
        try:
            a = central_jacobian(fun, e * np.asarray(scales, dtype=float))
            rows.append(StudyRow(e, a, spectral_radius(a)))
        except NoPeriodicOrbitError as exc:
            rows.append(StudyRow(e, None, None, error=str(exc)))
    for r, nxt in itertools.pairwise(rows):
        if r.jacobian is not None and nxt.jacobian is not None:
            r.change = float(np.linalg.norm(r.jacobian - nxt.jacobian)
                             / max(np.linalg.norm(nxt.jacobian), 1e-300))
    return rows


def choose_step(rows: Sequence[StudyRow]) -> int:
    """Index of the row to use: the Jacobian that agrees best with its neighbours.

    For every row with a Jacobian, the larger of its relative changes to the rows before and
    after (one neighbour at the ends); the smallest wins, ties to the larger step.
    """
    valid = [i for i, r in enumerate(rows) if r.jacobian is not None]
    if not valid:
        raise NoPeriodicOrbitError("no step of the study gave a Jacobian: "
                                   + "; ".join(f"eps {r.eps:g}: {r.error}" for r in rows))
    if len(valid) == 1:
        return valid[0]
    best, best_score = valid[0], math.inf
    for i in valid:
        near = []
        if i > 0 and rows[i - 1].change is not None:
            near.append(rows[i - 1].change)
        if rows[i].change is not None:
            near.append(rows[i].change)
        score = max(near) if near else math.inf
        if score < best_score:
            best, best_score = i, score
    return best


# ------------------------------------------------------------------------------ ERA
@dataclass
class Realization:
    """A linear model ``z_{k+1} = a z_k``, ``d_k = c a^(k-1) b delta0`` fitted by ERA.

    Coordinates are scaled (state / scales); ``hankel_sv`` are the singular values of the
    Hankel matrix, ``order`` how many were kept.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    hankel_sv: np.ndarray
    order: int
    scales: np.ndarray

    def predict(self, delta0: np.ndarray, strides: int) -> np.ndarray:
        """Deviations at strides 1..``strides`` after ``delta0`` (state units), (strides, m)."""
        z = self.b @ (np.asarray(delta0, dtype=float) / self.scales)
        out = []
        for _ in range(strides):
            out.append(self.scales * (self.c @ z))
            z = self.a @ z
        return np.array(out)

    @property
    def eigenvalues(self) -> np.ndarray:
        return sorted_eigenvalues(self.a)


def era(markov: np.ndarray, scales: np.ndarray = STATE_SCALES,
        tolerance: float = ERA_TOLERANCE) -> Realization:
    """Eigensystem realization (Ho-Kalman) from the Markov parameters of a map.

    Parameters
    ----------
    markov : ndarray, shape (k, m, n)
        ``markov[i] = d x_{i+1} / d delta0``: the deviation at stride ``i + 1`` per unit
        perturbation at the start. ``markov[0]`` is the Jacobian ``A``; when the observed
        states are not the whole state the later ones also carry what they do not hold, so
        the realization's eigenvalues are the modes of the full map that they see.
    scales : ndarray, shape (m,)
        The fit is made in units of these.
    tolerance : float
        Hankel singular values below ``tolerance`` times the largest are dropped.

    Returns
    -------
    Realization
        Of order <= m * (k // 2).
    """
    y = np.asarray(markov, dtype=float)
    if y.ndim != 3 or len(y) < 2:
        raise ValueError(f"era needs the Markov parameters of >= 2 strides, shape (k, m, n); "
                         f"got shape {y.shape}")
    d = np.asarray(scales, dtype=float)
    ys = y / d[None, :, None] * d[None, None, :]
    p = len(ys) // 2
    h0 = np.block([[ys[i + j] for j in range(p)] for i in range(p)])
    h1 = np.block([[ys[i + j + 1] for j in range(p)] for i in range(p)])
    u, sv, vt = np.linalg.svd(h0)
    r = max(1, int(np.sum(sv > tolerance * sv[0])))
    s_half, s_inv = np.sqrt(sv[:r]), 1.0 / np.sqrt(sv[:r])
    a = (s_inv[:, None] * (u[:, :r].T @ h1 @ vt[:r].T)) * s_inv[None, :]
    m, n = ys.shape[1:]
    b = (s_half[:, None] * vt[:r])[:, :n]
    c = (u[:, :r] * s_half[None, :])[:m]
    return Realization(a, b, c, sv, r, d)


def predict_powers(a: np.ndarray, delta0: np.ndarray, strides: int) -> np.ndarray:
    """``A^k delta0`` for k = 1..``strides``, shape (strides, n)."""
    out, x = [], np.asarray(delta0, dtype=float)
    for _ in range(strides):
        x = a @ x
        out.append(x)
    return np.array(out).reshape(strides, len(x))
