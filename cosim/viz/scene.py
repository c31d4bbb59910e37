"""What an animation draws: the robot's geometry, its drawing kinematics, runs sampled at frames.

A plain numpy core shared by the headless renderer (:mod:`cosim.viz.mpl_frames`) and the Exudyn
viewer (:mod:`cosim.viz.exudyn_viewer`); it knows nothing about pixels.

* :class:`Geometry` holds the lengths a drawing needs (``params/mech.toml``, overridden by what a
  run's ``system.toml`` set for the plant); :class:`Terrain` the ground the run stood on
  (``[ground]``, likewise), its heights from the plant's own terrain function.
* :func:`leg_points` and :func:`body_corners` are a vectorized forward kinematics of the thesis
  layout (``params.contract``): ``R = Rz(yaw) Ry(pitch) Rx(roll)``, hips at
  ``(±L/2, ±W/2, 0)`` in the body frame, HAA about body x, HFE and KFE about the abducted y
  axis, the leg planar in the HAA frame. It reproduces the plant's own foot kinematics
  (:func:`plant.quadruped.contact.foot_jacobians`) to round-off without importing its compiled
  kernel.
* :func:`load_track` reads the columns of a run; :func:`sample` resamples it at frame times
  (continuous signals linearly, ``contact`` as a zero-order hold) and runs the kinematics for
  all frames at once.
"""

from __future__ import annotations

import logging
import tomllib
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np
from quadcosim.cosim.results.reading import RunData
from quadcosim.cosim.results.run_folder import SYSTEM_FILE
from quadcosim.params.contract import (
    ATTITUDE,
    CONTACT_NAMES,
    GRF_NAMES,
    JOINT_ANGLES,
    JOINTS,
    LEG_SIGNS,
    N_LEGS,
    N_Q,
    P_FOOT_NAMES,
    POSITION,
    Q_NAMES,
    vector_span,
)
from quadcosim.plant.quadruped.params import Ground, load_mech

from quadcosim import params as _params

log = logging.getLogger(__name__)

#: points drawn on each leg, in order along the leg (index into axis 2 of :func:`leg_points`)
LEG_POINTS: tuple[str, ...] = (*JOINTS, "foot")
#: the six faces of the body box as indices into :func:`body_corners` (outward normals
#: -x, +x, -y, +y, -z, +z; corner ``i`` has the signs of bits 2, 1, 0 of ``i`` along x, y, z)
BOX_FACES: np.ndarray = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1],
                                  [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
#: outward unit normals of :data:`BOX_FACES`, body frame
BOX_NORMALS: np.ndarray = np.array([[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0],
                                    [0, 0, -1], [0, 0, 1]])
#: plant parameters (``params/mech.toml`` keys) that change the drawing -> Geometry field
GEOMETRY_KEYS: dict[str, str] = {
    "body.length": "body_length", "body.width": "body_width", "body.height": "body_height",
    "hip.length": "l_hip", "thigh.length": "l_thigh", "shank.length": "l_shank",
}
#: largest difference between drawn and recorded foot positions (``p_foot``) before a warning
#: that the drawing's geometry is not the run's (m); recorded values have 12 digits
FOOT_CHECK_TOLERANCE = 1e-6


class AnimateError(ValueError):
    """Input an animation cannot use (run folder, columns, options); the message names it."""


# ------------------------------------------------------------------------------ geometry
@dataclass(frozen=True)
class Geometry:
    """Lengths of the drawn robot (m); the meaning of each is in ``params/mech.toml``.

    Attributes
    ----------
    body_length, body_width, body_height : float
        Body box, centred on the CoG; hips at ``(±length/2, ±width/2, 0)``, body frame.
    l_hip : float
        HAA axis to HFE axis, along the leg's -z.
    l_thigh, l_shank : float
        HFE to KFE, KFE to the foot contact point.
    """

    body_length: float
    body_width: float
    body_height: float
    l_hip: float
    l_thigh: float
    l_shank: float

    @classmethod
    def from_mech(cls, mech=None) -> Geometry:
        """From a :class:`plant.quadruped.params.MechParams` (default: ``params/mech.toml``)."""
        if mech is None:
            mech = load_mech()
        return cls(mech.body.length, mech.body.width, mech.body.height,
                   mech.hip.length, mech.thigh.length, mech.shank.length)

    @classmethod
    def for_run(cls, folder: str | Path) -> Geometry:
        """The geometry a run simulated: ``params/mech.toml`` overridden by the plant's
        parameter files and start values in the run's ``system.toml`` (if it has one)."""
        base = cls.from_mech()
        values: dict[str, float] = {}
        path = Path(folder) / SYSTEM_FILE
        for unit in _plant_units(folder):
            for file in unit.get("parameters", []):
                values.update(_geometry_in_parameter_file(Path(file), path.parent))
            for key, value in unit.get("start", {}).items():
                if key in GEOMETRY_KEYS:
                    values[key] = float(value)
        if not values:
            return base
        log.info("%s: drawing with %s", path, values)
        return replace(base, **{GEOMETRY_KEYS[k]: v for k, v in values.items()})

    @property
    def hip_offsets(self) -> np.ndarray:
        """HAA joint positions, body frame, legs FL, FR, RL, RR; shape (4, 3) (m)."""
        s = np.asarray(LEG_SIGNS, dtype=float)
        return np.column_stack([s[:, 0] * self.body_length / 2, s[:, 1] * self.body_width / 2,
                                np.zeros(N_LEGS)])

    @property
    def leg_length(self) -> float:
        """HAA to foot with the leg straight (m)."""
        return self.l_hip + self.l_thigh + self.l_shank


def _plant_units(folder: str | Path) -> list[dict]:
    """The plant units' tables in a run's ``system.toml`` (none without a readable one)."""
    path = Path(folder) / SYSTEM_FILE
    if not path.is_file():
        return []
    try:
        system = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        log.warning("%s: not readable (%s); drawing what params/mech.toml says", path, exc)
        return []
    return [unit for name, unit in system.get("units", {}).items()
            if unit.get("role") == "plant" or name == "plant"]


@dataclass(frozen=True)
class Terrain:
    """The ground a run's plant stood on (``[ground]`` of ``params/mech.toml`` with the
    ``ground.*`` start values of the run's plant); heights from the plant's terrain function
    (:func:`plant.quadruped.contact.terrain`)."""

    ground: Ground

    @classmethod
    def for_run(cls, folder: str | Path) -> Terrain:
        starts = {k: v for unit in _plant_units(folder)
                  for k, v in unit.get("start", {}).items() if k.startswith("ground.")}
        mech = load_mech()
        try:
            mech = _params.replace(mech, starts, source=str(Path(folder) / SYSTEM_FILE))
        except _params.ParameterError as exc:
            log.warning("%s; drawing flat ground", exc)
        return cls(mech.ground)

    @property
    def flat(self) -> bool:
        return self.ground.terrain == "flat"

    @cached_property
    def _packed(self) -> np.ndarray:
        from quadcosim.plant.quadruped import ground  # lazy: read a height map once, when drawn

        return ground.ground_vector(self.ground)

    def heights(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain heights (m, world z) at world points ``(x, y)`` (arrays of one shape)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.flat:
            return np.zeros(x.shape)
        from quadcosim.plant.quadruped import contact  # lazy: the compiled kernel, when drawn

        gv = self._packed
        return np.array([contact.terrain(gv, a, b)[0] for a, b in zip(x.ravel(), y.ravel(),
                                                                        strict=True)]
                        ).reshape(x.shape)


FLAT = Terrain(load_mech().ground)


def _geometry_in_parameter_file(path: Path, base: Path) -> dict[str, float]:
    """Geometry entries ``{"body.length": value, ...}`` of a parameter file (mech.toml layout)."""
    path = path if path.is_absolute() else base / path
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        log.warning("%s: not readable (%s); its geometry is not drawn", path, exc)
        return {}
    out = {}
    for key in GEOMETRY_KEYS:
        section, name = key.split(".")
        entry = data.get(section, {}).get(name)
        if isinstance(entry, dict) and "value" in entry:
            out[key] = float(entry["value"])
    return out


# ------------------------------------------------------------------------------ kinematics
def rotation_matrices(rpy: np.ndarray) -> np.ndarray:
    """Body-to-world rotations ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    The one rotation helper of ``cosim`` (the drawing, the renderer, the viewer); it is the
    vectorized :func:`controller.kinematics.rotation_matrix`, same formula and operation order.

    Parameters
    ----------
    rpy : ndarray, shape (..., 3)
        Roll, pitch, yaw (rad), i.e. ``q[ATTITUDE]`` (``q[3:6]``).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    rpy = np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    R = np.empty((*rpy.shape[:-1], 3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def _as_frames(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != N_Q or q.ndim not in (1, 2):
        raise ValueError(f"q: expected shape ({N_Q},) or (n, {N_Q}), got {q.shape}")
    return q.reshape(-1, N_Q)


def leg_points(q: np.ndarray, geom: Geometry) -> np.ndarray:
    """World positions of the HAA, HFE and KFE joints and the foot of every leg.

    Parameters
    ----------
    q : ndarray, shape (18,) or (n, 18)
        Generalized coordinates, thesis layout (``params.contract``).
    geom : Geometry

    Returns
    -------
    ndarray, shape (n, 4, 4, 3)
        ``[frame, leg (FL FR RL RR), point (HAA HFE KFE foot), xyz]``, world frame (m); ``n = 1``
        for a single ``q``.
    """
    q = _as_frames(q)
    R = rotation_matrices(q[:, ATTITUDE])
    joints = q[:, JOINT_ANGLES].reshape(-1, N_LEGS, len(JOINTS))
    haa, hfe, kfe = joints[..., 0], joints[..., 1], joints[..., 2]
    ca, sa = np.cos(haa), np.sin(haa)
    # the leg is planar (x, z) in the HAA frame; Rx(haa) maps (x, 0, z) to (x, -sa z, ca z)
    x = np.zeros((*joints.shape[:2], 4))
    z = np.zeros_like(x)
    z[..., 1] = -geom.l_hip
    x[..., 2] = -geom.l_thigh * np.sin(hfe)
    z[..., 2] = z[..., 1] - geom.l_thigh * np.cos(hfe)
    x[..., 3] = x[..., 2] - geom.l_shank * np.sin(hfe + kfe)
    z[..., 3] = z[..., 2] - geom.l_shank * np.cos(hfe + kfe)
    body = np.stack([x, -sa[..., None] * z, ca[..., None] * z], axis=-1)
    body += geom.hip_offsets[None, :, None, :]
    return q[:, None, None, POSITION] + np.einsum("nij,nlpj->nlpi", R, body)


def body_corners(q: np.ndarray, geom: Geometry) -> np.ndarray:
    """World positions of the 8 corners of the body box (see :data:`BOX_FACES`).

    Parameters
    ----------
    q : ndarray, shape (18,) or (n, 18)
    geom : Geometry

    Returns
    -------
    ndarray, shape (n, 8, 3)
        World frame (m).
    """
    q = _as_frames(q)
    half = np.array([geom.body_length, geom.body_width, geom.body_height]) / 2
    signs = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)]) * 2.0 - 1.0
    return q[:, None, POSITION] + np.einsum("nij,cj->nci", rotation_matrices(q[:, ATTITUDE]),
                                            signs * half)


# ------------------------------------------------------------------------------ runs
@dataclass(frozen=True)
class Track:
    """The columns of one run an animation uses, as recorded.

    Attributes
    ----------
    label : str
        The run's label (scenario or folder name).
    time : ndarray, shape (m,)
        Recorded times (s).
    q : ndarray, shape (m, 18)
    contact : ndarray of bool, shape (m, 4), or None
        ``contact[1..4]``; None if not recorded (then derived from foot height z <= 0).
    grf : ndarray, shape (m, 4, 3), or None
        Ground reaction force on each foot, world frame (N); None if not recorded.
    geometry : Geometry
    fell_at : float or None
        Time of a detected fall (s), from ``summary.json``.
    terrain : Terrain
        The ground the run stood on.
    """

    label: str
    time: np.ndarray
    q: np.ndarray
    contact: np.ndarray | None
    grf: np.ndarray | None
    geometry: Geometry
    fell_at: float | None = None
    terrain: Terrain = FLAT

    @property
    def start(self) -> float:
        return float(self.time[0])

    @property
    def end(self) -> float:
        return float(self.time[-1])


def _columns(run: RunData, vector: list[str], required: bool) -> np.ndarray | None:
    """The columns of a contract vector (``Q_NAMES``: ``q[i]``, or ``plant.q[i]``) as an
    (m, n) array."""
    names = [name if run.has(name) or not run.has(f"plant.{name}") else f"plant.{name}"
             for name in vector]
    missing = [nm for nm in names if not run.has(nm)]
    if not missing:
        return np.column_stack([np.asarray(run.column(nm), dtype=float) for nm in names])
    if required:
        raise AnimateError(
            f"{run.results_path}: missing column(s) {', '.join(missing[:4])}"
            + (f" and {len(missing) - 4} more" if len(missing) > 4 else "")
            + f"; an animation needs time and {vector_span(vector)}")
    if len(missing) < len(vector):
        log.warning("%s: only some of %s recorded; not drawn", run.path, vector_span(vector))
    return None


def load_track(run: RunData, geometry: Geometry | None = None) -> Track:
    """The columns of ``run`` that a drawing needs.

    Raises
    ------
    AnimateError
        No ``time`` or ``q[1..18]`` column, non-finite or decreasing times.
    """
    if not run.has("time"):
        raise AnimateError(f"{run.results_path}: no 'time' column")
    time = np.asarray(run.column("time"), dtype=float)
    q = _columns(run, Q_NAMES, required=True)
    if np.any(np.diff(time) < 0) or not np.all(np.isfinite(time)):
        raise AnimateError(f"{run.results_path}: time is not finite and non-decreasing")
    contact = _columns(run, CONTACT_NAMES, required=False)
    grf = _columns(run, GRF_NAMES, required=False)
    geometry = geometry or Geometry.for_run(run.path)
    p_foot = _columns(run, P_FOOT_NAMES, required=False)
    if p_foot is not None:
        _check_feet(run, q, p_foot, geometry)
    fall = run.summary.get("fall") or {}
    return Track(
        label=run.label, time=time, q=q,
        contact=None if contact is None else contact > 0.5,
        grf=None if grf is None else grf.reshape(-1, N_LEGS, 3),
        geometry=geometry,
        fell_at=fall.get("time") if isinstance(fall, dict) else None,
        terrain=Terrain.for_run(run.path),
    )


def _check_feet(run: RunData, q: np.ndarray, p_foot: np.ndarray, geometry: Geometry) -> float:
    """Warn if the drawn feet are not where the plant recorded them (another geometry)."""
    rows = np.unique(np.linspace(0, len(q) - 1, 5).round().astype(int))
    drawn = leg_points(q[rows], geometry)[:, :, -1, :]
    err = float(np.max(np.abs(drawn - p_foot[rows].reshape(-1, N_LEGS, 3))))
    if err > FOOT_CHECK_TOLERANCE:
        log.warning("%s: the drawn feet are up to %.3g m from the recorded p_foot; the run used "
                    "another geometry than %s", run.path, err, geometry)
    return err


def frame_times(start: float, end: float, fps: float, speed: float = 1.0) -> np.ndarray:
    """Simulation times of the frames of a video of ``[start, end]`` (s).

    Frame ``k`` shows ``start + k speed / fps``; the last frame is the last one at or before
    ``end`` (a tolerance of 1e-9 frame absorbs round-off).

    Raises
    ------
    AnimateError
        ``fps`` or ``speed`` not positive, or ``end < start``.
    """
    if not fps > 0 or not speed > 0:
        raise AnimateError(f"fps = {fps}, speed = {speed}: both must be > 0")
    if end < start:
        raise AnimateError(f"time range [{start:g}, {end:g}] s is empty")
    dt = speed / fps
    n = int(np.floor((end - start) / dt + 1e-9)) + 1
    return start + dt * np.arange(n)


@dataclass(frozen=True)
class Frames:
    """One run at the frame times, with its drawing kinematics done.

    Attributes
    ----------
    label : str
    time : ndarray, shape (k,)
        Simulation time each frame shows (s); frames past the run's end hold its last state.
    ended : ndarray of bool, shape (k,)
        Whether the frame is past the run's last recorded time.
    q : ndarray, shape (k, 18)
    legs : ndarray, shape (k, 4, 4, 3)
        :func:`leg_points`, world frame (m).
    corners : ndarray, shape (k, 8, 3)
        :func:`body_corners`, world frame (m).
    contact : ndarray of bool, shape (k, 4)
    grf : ndarray, shape (k, 4, 3), or None
        World frame (N).
    geometry : Geometry
    terrain : Terrain
    """

    label: str
    time: np.ndarray
    ended: np.ndarray
    q: np.ndarray
    legs: np.ndarray
    corners: np.ndarray
    contact: np.ndarray
    grf: np.ndarray | None
    geometry: Geometry
    terrain: Terrain = FLAT

    def __len__(self) -> int:
        return len(self.time)

    @property
    def body_center(self) -> np.ndarray:
        """Body CoG, world frame, shape (k, 3) (m)."""
        return self.q[:, POSITION]


def sample(track: Track, times: np.ndarray) -> Frames:
    """Resample ``track`` at ``times`` (s) and compute its drawing kinematics.

    ``q`` and ``grf`` are interpolated linearly, ``contact`` is held from the last recorded
    time at or before the frame (as the plant outputs it). Times outside the recorded range show
    the first or last recorded state. Without recorded contacts, a foot is in contact when its
    height is <= 0 (the contract's definition).
    """
    times = np.asarray(times, dtype=float)
    t = np.clip(times, track.start, track.end)
    q = np.column_stack([np.interp(t, track.time, track.q[:, j]) for j in range(N_Q)])
    legs = leg_points(q, track.geometry)
    if track.contact is not None:
        idx = np.clip(np.searchsorted(track.time, t, side="right") - 1, 0, len(track.time) - 1)
        contact = track.contact[idx]
    else:
        feet = legs[:, :, -1, :]
        contact = feet[..., 2] <= track.terrain.heights(feet[..., 0], feet[..., 1])
    grf = None
    if track.grf is not None:
        flat = track.grf.reshape(len(track.time), -1)
        grf = np.column_stack([np.interp(t, track.time, flat[:, j])
                               for j in range(flat.shape[1])]).reshape(-1, N_LEGS, 3)
    return Frames(label=track.label, time=times, ended=times > track.end + 1e-12, q=q,
                  legs=legs, corners=body_corners(q, track.geometry), contact=contact, grf=grf,
                  geometry=track.geometry, terrain=track.terrain)
