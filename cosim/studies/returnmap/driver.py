"""Evaluating the return map with the co-simulation (:class:`ReturnMap`).

One run of the system through the :class:`~cosim.master.core.Master` (FMUs as in any run)
trots until ``settle_time``; at the first apex after it the master saves a snapshot
(:meth:`~cosim.master.core.Master.save_state`: ``fmi2GetFMUstate`` of every unit) and runs on
unperturbed for the strides the check needs (the reference). Every evaluation of the map
restores the snapshot (``fmi2SetFMUstate``, exact), changes the plant's base state by
``delta`` through its ``kick_q``/``kick_dq``/``kick_count`` inputs (applied at the start of
the next step; the controller samples the changed state one step later, as any measurement)
and runs to the apex two apexes later: about one stride.
"""

from __future__ import annotations

import logging
import math
import time as _time

import numpy as np
from quadcosim.cosim.analysis.frames import heading_velocity
from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.errors import ConfigError, CosimError
from quadcosim.cosim.master.core import Master, MasterSnapshot
from quadcosim.cosim.studies.returnmap.apex import PLANT_OUTPUTS, Apex
from quadcosim.cosim.studies.returnmap.errors import NoPeriodicOrbitError, ReturnMapError
from quadcosim.cosim.studies.returnmap.options import ReturnMapOptions
from quadcosim.params.contract import BASE_NAMES, CONTACT_NAMES, vector_names

log = logging.getLogger(__name__)

#: no apex for this long means there is no trot (s); a trot in place has one every ~0.32 s
MAX_APEX_INTERVAL = 1.5
#: the plant inputs that change its base state (q[0:6], dq[0:6]) once when the count changes
KICK_Q_NAMES = vector_names("kick_q", len(BASE_NAMES))
KICK_DQ_NAMES = vector_names("kick_dq", len(BASE_NAMES))
KICK_COUNT_NAME = "kick_count"
#: where the map state's components go in the kick vectors (base coordinate indices)
_X, _Y, _ROLL, _PITCH = (BASE_NAMES.index(n) for n in ("x", "y", "roll", "pitch"))


class _Probe:
    """Reads the map state from the plant's live output buffers after every step."""

    def __init__(self, master: Master, plant: str) -> None:
        real = master.out_ports.get(plant, {}).get("Real")
        boolean = master.out_ports.get(plant, {}).get("Boolean")
        need = [*PLANT_OUTPUTS.values()]
        if real is None or not all(n in real.names for n in need):
            raise ReturnMapError(f"unit '{plant}' has not all of the outputs the return map "
                                 f"reads ({', '.join(need)})")
        self.values = real.values
        self.idx = {k: real.names.index(n) for k, n in PLANT_OUTPUTS.items()}
        if boolean is not None and all(n in boolean.names for n in CONTACT_NAMES):
            self.contact = boolean.values
            self.icontact = [boolean.names.index(n) for n in CONTACT_NAMES]
        else:
            raise ReturnMapError(f"unit '{plant}' has no outputs {', '.join(CONTACT_NAMES)}")

    def read(self) -> tuple[float, float, bool, np.ndarray]:
        """``(z, vz, airborne, state)`` at the current communication point."""
        v, i = self.values, self.idx
        vx, vy = heading_velocity(v[i["vx"]], v[i["vy"]], v[i["yaw"]])
        state = np.array([vx, vy, v[i["roll"]], v[i["pitch"]], v[i["roll_rate"]],
                          v[i["pitch_rate"]]])
        airborne = not any(self.contact[k] for k in self.icontact)
        return float(v[i["z"]]), float(v[i["vz"]]), airborne, state

    @property
    def yaw(self) -> float:
        return float(self.values[self.idx["yaw"]])

    def tilt(self) -> tuple[float, float, float]:
        v, i = self.values, self.idx
        return float(v[i["z"]]), float(v[i["roll"]]), float(v[i["pitch"]])


class _KickInputs:
    """The plant's kick inputs: an instantaneous change of its base state."""

    def __init__(self, master: Master, plant: str) -> None:
        u = master.units[plant]
        names = KICK_Q_NAMES + KICK_DQ_NAMES
        missing = [n for n in [*names, KICK_COUNT_NAME] if n not in u.variables]
        if missing:
            raise ReturnMapError(f"unit '{plant}' has no input(s) {', '.join(missing)}: the "
                                 "return map perturbs the plant's state through them")
        self.unit = u
        self.vr_real = [u.variables[n].valueReference for n in names]
        self.vr_count = [u.variables[KICK_COUNT_NAME].valueReference]

    def apply(self, delta: np.ndarray, yaw: float) -> None:
        """Apply ``delta`` (map state units, heading-frame velocities) at the next step."""
        c, s = math.cos(yaw), math.sin(yaw)
        dvx, dvy, droll, dpitch, dwr, dwp = (float(x) for x in delta)
        kick_q = [0.0] * len(BASE_NAMES)
        kick_dq = [0.0] * len(BASE_NAMES)
        kick_q[_ROLL], kick_q[_PITCH] = droll, dpitch
        kick_dq[_X], kick_dq[_Y] = c * dvx - s * dvy, s * dvx + c * dvy  # heading -> world
        kick_dq[_ROLL], kick_dq[_PITCH] = dwr, dwp
        u = self.unit
        (count,) = u.get_values("Integer", self.vr_count)
        u.set_values("Real", self.vr_real, kick_q + kick_dq)
        u.set_values("Integer", self.vr_count, [count + 1])


class ReturnMap:
    """The every-other-apex return map of a system, evaluated by co-simulation.

    Parameters
    ----------
    system : SystemConfig
        The system (gains already set as start values).
    options : ReturnMapOptions
        Settle time, plant unit, check strides.

    Notes
    -----
    Use as a context manager; :meth:`settle` first, then :meth:`evaluate` any number of
    times. ``runs`` and ``sim_time`` count the short runs and the simulated seconds.
    """

    def __init__(self, system: SystemConfig, options: ReturnMapOptions | None = None) -> None:
        self.options = options or ReturnMapOptions()
        self._strides = max(self.options.check_strides, self.options.markov_strides, 1)
        self.system = system
        self.fall = system.fall
        horizon = (self.options.settle_time + MAX_APEX_INTERVAL
                   + (self._strides + 2) * 2 * MAX_APEX_INTERVAL)
        self.master = Master(system, stop_time=system.start_time + horizon)
        self.snapshot: MasterSnapshot | None = None
        self.apex: Apex | None = None  # the apex of the snapshot
        self.start_state: np.ndarray | None = None  # map state at the snapshot's grid point
        self.reference: list[Apex] = []
        self.runs = 0
        self.sim_time = 0.0

    # ------------------------------------------------------------ life cycle
    def __enter__(self) -> ReturnMap:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the snapshot and the FMU instances."""
        if self.snapshot is not None:
            self.master.free_state(self.snapshot)
            self.snapshot = None
        self.master.close()

    def _plant_name(self) -> str:
        if self.options.plant:
            if self.options.plant not in self.master.units:
                raise ConfigError(f"return map: no unit {self.options.plant!r}; units: "
                                  f"{', '.join(self.master.units)}")
            return self.options.plant
        u = self.master.unit_with_role("plant") or self.master.units.get("plant")
        if u is None:
            raise ConfigError("return map: no unit with role 'plant' and none named 'plant'; "
                              f"units: {', '.join(self.master.units)}")
        return u.name

    # ------------------------------------------------------------ stepping
    def _step(self) -> None:
        try:
            self.master.step()
        except CosimError as exc:
            raise NoPeriodicOrbitError(f"the co-simulation failed at t = "
                                       f"{self.master.time:.4f} s: {exc}") from exc
        z, roll, pitch = self.probe.tilt()
        f = self.fall
        if f.enabled and (z < f.min_height or abs(roll) > f.max_tilt or abs(pitch) > f.max_tilt):
            raise NoPeriodicOrbitError(
                f"the robot fell at t = {self.master.time:.4f} s (height {z:.3f} m, roll "
                f"{roll:+.3f} rad, pitch {pitch:+.3f} rad; fall limits {f.min_height} m, "
                f"{f.max_tilt} rad)")

    def _run_to_apexes(self, count: int) -> list[Apex]:
        """Step until ``count`` more apexes have passed; return them (detected as they pass,
        interpolated as :func:`~.apex.detect_apexes` does)."""
        probe = self.probe
        h = self.master.h
        z0, vz0, air0, x0 = probe.read()
        t_prev = self.master.time
        found: list[Apex] = []
        t_last = t_prev
        while len(found) < count:
            self._step()
            t = self.master.time
            z, vz, air, x = probe.read()
            if vz0 > 0 >= vz and air and air0:
                s = vz0 / (vz0 - vz)
                found.append(Apex(t_prev + s * h, z0 + s * (z - z0), x0 + s * (x - x0)))
                t_last = t
            elif t - t_last > MAX_APEX_INTERVAL:
                raise NoPeriodicOrbitError(f"no apex (flight with the body height at a "
                                           f"maximum) between t = {t_last:.3f} s and {t:.3f} s:"
                                           " the robot does not trot")
            z0, vz0, air0, x0, t_prev = z, vz, air, x, t
        return found

    def settle(self) -> Apex:
        """Initialize, trot to the first apex after ``settle_time``, save the snapshot there.

        Also runs the reference: as many strides as the check or the Markov runs need,
        unperturbed.

        Returns
        -------
        Apex
            The apex of the snapshot (the fixed point estimate ``x*`` is its state).

        Raises
        ------
        NoPeriodicOrbitError
            If the robot falls or stops hopping.
        """
        m = self.master
        m.initialize()
        self.probe = _Probe(m, self._plant_name())
        self._kick = _KickInputs(m, self._plant_name())
        t_settle = m.t0 + self.options.settle_time
        wall = _time.perf_counter()
        last = m.time
        probe = self.probe
        _, vz0, air0, _ = probe.read()
        while m.time < t_settle:
            self._step()
            _, vz, air, _ = probe.read()
            if vz0 > 0 >= vz and air and air0:
                last = m.time
            elif m.time - last > MAX_APEX_INTERVAL and m.time - m.t0 > MAX_APEX_INTERVAL:
                raise NoPeriodicOrbitError(f"no apex between t = {last:.3f} s and "
                                           f"{m.time:.3f} s: the robot does not trot")
            vz0, air0 = vz, air
        (self.apex,) = self._run_to_apexes(1)
        self.start_state = probe.read()[3]
        self.yaw = probe.yaw
        self.snapshot = m.save_state()
        self.sim_time += m.time - m.t0
        t_snap = m.time
        self.reference = self._run_to_apexes(2 * self._strides)[1::2]
        self.sim_time += m.time - t_snap
        log.info("settled: apex at t = %.4f s, height %.4f m, state %s (%.2f s wall)",
                 self.apex.time, self.apex.height, np.round(self.apex.state, 5),
                 _time.perf_counter() - wall)
        return self.apex

    def trajectory(self, delta: np.ndarray, strides: int) -> list[Apex]:
        """Every other apex after the snapshot, ``strides`` of them, with ``delta`` applied.

        Parameters
        ----------
        delta : ndarray, shape (6,)
            Change of the map state at the snapshot (:data:`~.apex.STATE_NAMES` units).
        strides : int
            Map steps to run.
        """
        if self.snapshot is None:
            raise ReturnMapError("settle() first")
        m = self.master
        m.restore_state(self.snapshot)
        self._kick.apply(np.asarray(delta, dtype=float), self.yaw)
        t0 = m.time
        try:
            apexes = self._run_to_apexes(2 * strides)[1::2]
        finally:
            self.runs += 1
            self.sim_time += m.time - t0
        return apexes

    def evaluate(self, delta: np.ndarray) -> np.ndarray:
        """``F(x_s + delta)``: the map state two apexes after the snapshot, shape (6,)."""
        return self.trajectory(delta, 1)[0].state
