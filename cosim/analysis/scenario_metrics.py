"""Scenario metrics: strides, stride peaks and means, recovery, tracking, targets met.

Registered in :data:`cosim.analysis.registry.METRICS`:

``gait``
    Stride statistics of the whole run: the stride period, steady stride-peak ``|roll|`` and
    ``|pitch|``, steady stride-mean velocities, step peak heights (keys ``apex_height_*``),
    drift and heading error.
``targets``
    Every target a scenario lists under ``[[metric_options.targets]]``, each with its measured
    value and whether it was met, plus ``all_met``. "The robot never falls" is always the first
    target.

Definitions:

* A **stride** is the time between two touchdowns of the front-left foot (``contact[1]``). A
  touchdown is a rising edge of the contact flag after the foot was off the ground for at least
  :data:`MIN_AIRBORNE`: on the soft ground the flag flickers for a few milliseconds when a foot
  lands, and those bounces are not touchdowns. The standing start is not a touchdown.
* **Stride peak** of a signal: ``max |x|`` over a stride; **stride mean**: the mean of ``x`` over
  a stride (samples are equally spaced in time). Only strides that lie wholly inside a window
  count for it.
* **Step peak height**: the highest recorded body CoG height ``q[3]`` in a step, from one
  touchdown of either diagonal pair (FL or FR foot) to the next: two per stride. With a flight
  phase it is that flight's apex (:func:`cosim.analysis.frames.flight_apexes`) at sample
  resolution; it also exists without one. The metric keys (``apex_height_*``) and the target
  kind (``apex_band``) keep the name "apex".
* Signals: ``roll``, ``pitch``, ``yaw`` = ``q[4..6]`` (rad); ``z`` = ``q[3]`` (m); ``vx``, ``vy``
  = body CoG velocity in the heading frame (:func:`cosim.analysis.frames.heading_velocity`, m/s),
  the frame of the controller's ``vx_des``/``vy_des`` commands. Over a periodic stride the means
  of the body CoG and the whole-robot CoM velocity agree.
* **Recovery time** after a disturbance at ``t_d``: with the *level* = the mean stride value of
  the strides in ``[t_d - pre_window, t_d)``, it is ``t_s - t_d`` where ``t_s`` is the start of
  the first stride from which every later stride of the run stays within ``tolerance`` of the
  level (0 if none left the band). A stride that starts before ``t_d`` and ends after it counts
  as "after".

Target kinds (keys of one ``[[metric_options.targets]]`` table besides ``kind``, ``name`` and
``doc``; times in s, tolerances in the signal's unit):

==================  ===========================================================================
``drift``           ``max``: largest horizontal distance of the CoG from its start (m)
``distance``        ``min``: horizontal distance of the CoG at the end from its start (m)
``lateral_drift``   ``max``: largest ``|y - y0|`` of the CoG (m)
``apex_band``       ``tolerance``, ``from``: step peak heights after ``from`` within
                    +-tolerance of their mean
``stride_peak``     ``signal``, ``max``, ``from``: stride-peak ``|signal|`` after ``from`` < max
``recovery``        ``signal``, ``reduce`` (``peak``/``mean``), ``tolerance``, ``max_time``,
                    optional ``pre_window`` (default :data:`PRE_WINDOW`)
``tracking``        ``signal``, ``command`` (a recorded column such as ``vx_des``),
                    ``tolerance``, ``windows`` (``[[start, end], [start]]``, no end: to the end)
``heading_hold``    ``max_error_deg``, ``from``: ``|yaw - yaw_des|`` (deg)
``turn``            ``command_time``, ``band_deg``, ``max_settle_time``, ``max_overshoot_deg``:
                    a step of ``yaw_des`` at ``command_time``, settled when ``|yaw - yaw_des|``
                    stays within ``band_deg``
``push``            ``min_impulse``: the run survived a push whose impulse (the integral of
                    ``|F_ext|``, N s) is at least ``min_impulse``
==================  ===========================================================================

The disturbance time is ``metric_options.disturbance_time`` (default
:data:`DEFAULT_DISTURBANCE_TIME`); ``from`` defaults to
:data:`cosim.analysis.settle.DEFAULT_SETTLE_TIME`. :func:`format_targets` renders the table
that ``quadcosim run --scenario`` prints.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from quadcosim.cosim.analysis.columns import Columns, column_names
from quadcosim.cosim.analysis.frames import body_heading_velocity, heading_error
from quadcosim.cosim.analysis.registry import register_metric, registrar
from quadcosim.cosim.analysis.settle import DEFAULT_SETTLE_TIME, settle_time_option
from quadcosim.params.contract import BASE_Q_NAMES, F_EXT_NAMES, FL, FR, contact_name

log = logging.getLogger(__name__)

#: a foot must have been off the ground this long before a contact counts as a touchdown (s);
#: touchdown bounces on the 5e4 N/m ground last a few ms, a trot's swing lasts ~0.45 s
MIN_AIRBORNE = 0.05
#: when disturbances come unless a scenario says otherwise (s)
DEFAULT_DISTURBANCE_TIME = 5.0
#: the strides in this window before a disturbance give the level to return to (s)
PRE_WINDOW = 2.0

#: signal name -> unit
SIGNAL_UNITS: dict[str, str] = {"roll": "rad", "pitch": "rad", "yaw": "rad", "z": "m",
                                "vx": "m/s", "vy": "m/s"}
#: the feet whose touchdowns time the strides (FL) and the steps (FL and FR: one of each
#: diagonal pair)
STRIDE_FOOT = contact_name(FL)
STEP_FEET = (contact_name(FL), contact_name(FR))


# ------------------------------------------------------------------------------ signals
def signal(cols: Columns, name: str) -> np.ndarray:
    """One of the signals of the module docstring from the recorded columns.

    Parameters
    ----------
    cols : mapping or structured array
        Recorded columns by FMI name (``time``, ``q[1..18]``, ``dq[1..18]``, ...).
    name : str
        ``roll``, ``pitch``, ``yaw``, ``z``, ``vx`` or ``vy``.

    Returns
    -------
    ndarray, shape (n,)
        Radians, metres or metres per second.
    """
    if name in SIGNAL_UNITS and name in BASE_Q_NAMES:
        return np.asarray(cols[BASE_Q_NAMES[name]], dtype=float)
    if name in ("vx", "vy"):
        forward, sideways = body_heading_velocity(cols)
        return forward if name == "vx" else sideways
    raise ValueError(f"unknown signal {name!r}; expected one of {', '.join(SIGNAL_UNITS)}")


def touchdowns(t: np.ndarray, contact: np.ndarray, min_airborne: float = MIN_AIRBORNE
               ) -> np.ndarray:
    """Touchdown times of one foot (s): rising edges after >= ``min_airborne`` off the ground.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s), increasing.
    contact : ndarray, shape (n,)
        Contact flag of the foot (bool or 0/1).
    min_airborne : float
        Shortest time off the ground before a contact counts (s).

    Returns
    -------
    ndarray
        Times of the samples at which the foot touched down; a contact at the first sample (the
        standing start) is not a touchdown.
    """
    c = np.asarray(contact) > 0.5
    rising = np.flatnonzero(c[1:] & ~c[:-1]) + 1
    falling = np.flatnonzero(~c[1:] & c[:-1]) + 1  # first sample off the ground
    out = []
    for i in rising:
        k = np.searchsorted(falling, i, side="right") - 1
        off_since = t[falling[k]] if k >= 0 else (t[0] if not c[0] else None)
        if off_since is not None and t[i] - off_since >= min_airborne - 1e-12:
            out.append(t[i])
    return np.asarray(out, dtype=float)


@dataclass(frozen=True)
class Strides:
    """Consecutive strides: stride ``k`` is ``[start[k], end[k])`` (s)."""

    start: np.ndarray
    end: np.ndarray

    @classmethod
    def from_touchdowns(cls, td: np.ndarray) -> Strides:
        td = np.asarray(td, dtype=float)
        return cls(td[:-1], td[1:])

    def __len__(self) -> int:
        return len(self.start)

    @property
    def period(self) -> np.ndarray:
        """Duration of each stride (s)."""
        return self.end - self.start

    def inside(self, lo: float = -math.inf, hi: float = math.inf) -> np.ndarray:
        """Boolean mask of the strides lying wholly in ``[lo, hi]``."""
        return (self.start >= lo - 1e-9) & (self.end <= hi + 1e-9)


def fl_strides(cols: Columns) -> Strides:
    """The strides of a run: between touchdowns of the front-left foot (``contact[1]``)."""
    t = np.asarray(cols["time"], dtype=float)
    return Strides.from_touchdowns(touchdowns(t, cols[STRIDE_FOOT]))


def stride_values(t: np.ndarray, x: np.ndarray, strides: Strides, reduce: str) -> np.ndarray:
    """``peak`` (max ``|x|``) or ``mean`` of ``x`` over each stride, shape ``(len(strides),)``."""
    i0 = np.searchsorted(t, strides.start - 1e-12)
    i1 = np.searchsorted(t, strides.end - 1e-12)
    if reduce == "peak":
        return np.array([np.max(np.abs(x[a:b])) if b > a else np.nan for a, b in zip(i0, i1,
                                                                                    strict=True)])
    if reduce == "mean":
        return np.array([np.mean(x[a:b]) if b > a else np.nan for a, b in zip(i0, i1,
                                                                             strict=True)])
    raise ValueError(f"reduce = {reduce!r}: expected 'peak' or 'mean'")


def step_peak_heights(cols: Columns) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and heights (m) of the step peaks: the highest recorded ``q[3]`` from one
    touchdown of either diagonal pair to the next.

    The pairs' touchdowns are those of the FL foot (pair FL+RR) and of the FR foot (FR+RL).
    Not interpolated and not limited to flight: where the step has a flight phase this is its
    flight apex (:func:`cosim.analysis.frames.flight_apexes`, interpolated to ``dq[3] = 0``)
    at sample resolution, at or a little above the interpolated height.
    """
    t = np.asarray(cols["time"], dtype=float)
    z = signal(cols, "z")
    td = np.sort(np.concatenate([touchdowns(t, cols[foot]) for foot in STEP_FEET]))
    times, heights = [], []
    for a, b in zip(np.searchsorted(t, td[:-1]), np.searchsorted(t, td[1:]), strict=True):
        if b > a:
            k = a + int(np.argmax(z[a:b]))
            times.append(t[k])
            heights.append(z[k])
    return np.asarray(times), np.asarray(heights)


def recovery_time(strides: Strides, values: np.ndarray, t_d: float, tolerance: float,
                  pre_window: float = PRE_WINDOW) -> tuple[float, float, float]:
    """Recovery of a stride signal after a disturbance at ``t_d`` (see the module docstring).

    Returns
    -------
    recovery : float
        ``t_s - t_d`` (s); ``inf`` if the last stride is still out of the band, ``nan`` without
        strides before or after the disturbance.
    level : float
        Mean stride value before the disturbance.
    worst : float
        Largest deviation from the level of a stride after the disturbance.
    """
    before = strides.inside(t_d - pre_window, t_d) & np.isfinite(values)
    after = (strides.end > t_d) & np.isfinite(values)
    if not before.any() or not after.any():
        return math.nan, math.nan, math.nan
    level = float(np.mean(values[before]))
    dev = np.abs(values[after] - level)
    starts = strides.start[after]
    out = np.flatnonzero(dev > tolerance)
    if len(out) == 0:
        return 0.0, level, float(dev.max())
    k = out[-1] + 1
    if k >= len(starts):
        return math.inf, level, float(dev.max())
    return max(0.0, float(starts[k] - t_d)), level, float(dev.max())


# ------------------------------------------------------------------------------ metric: gait
@register_metric("gait")
def gait_metrics(run, options: Mapping[str, Any]) -> dict[str, Any]:
    """Stride statistics of a run (see the module docstring); ``settle_time`` option (s)."""
    return gait_summary(run.results, settle_time_option(options))


def gait_summary(cols: Columns, settle_time: float = DEFAULT_SETTLE_TIME) -> dict[str, Any]:
    """:func:`gait_metrics` on plain columns (also for runs of the bare cores)."""
    t = np.asarray(cols["time"], dtype=float)
    st = fl_strides(cols)
    steady = st.inside(settle_time)
    out: dict[str, Any] = {"strides": len(st), "steady_strides": int(steady.sum())}
    if steady.any():
        out["stride_period_median"] = float(np.median(st.period[steady]))
        for name in ("roll", "pitch"):
            v = stride_values(t, signal(cols, name), st, "peak")[steady]
            out[f"stride_peak_abs_{name}_mean"] = float(np.mean(v))
            out[f"stride_peak_abs_{name}_max"] = float(np.max(v))
        for name in ("vx", "vy"):
            v = stride_values(t, signal(cols, name), st, "mean")[steady]
            out[f"stride_mean_{name}_mean"] = float(np.mean(v))
            out[f"stride_mean_{name}_min"] = float(np.min(v))
            out[f"stride_mean_{name}_max"] = float(np.max(v))
    ta, za = step_peak_heights(cols)
    za = za[ta >= settle_time]
    if len(za):
        out["apex_height_mean"] = float(np.mean(za))
        out["apex_height_max_deviation"] = float(np.max(np.abs(za - np.mean(za))))
    x, y = (np.asarray(cols[BASE_Q_NAMES[n]], dtype=float) for n in ("x", "y"))
    d = np.hypot(x - x[0], y - y[0])
    out["drift_max"] = float(d.max())
    out["drift_final"] = float(d[-1])
    out["lateral_drift_max"] = float(np.max(np.abs(y - y[0])))
    if "yaw_des" in column_names(cols):
        err = _heading_error(cols)
        out["heading_error_max_deg"] = float(np.degrees(np.max(np.abs(err))))
    return out


def _heading_error(cols: Columns) -> np.ndarray:
    """Recorded yaw against the controller's ``yaw_des`` command (rad, wrapped)."""
    return heading_error(signal(cols, "yaw"), np.asarray(cols["yaw_des"], dtype=float))


# ------------------------------------------------------------------------------ targets
@dataclass
class Context:
    """What the target functions share for one run."""

    cols: Columns
    t: np.ndarray
    strides: Strides
    fell: bool
    fall_time: float | None
    disturbance_time: float

    @property
    def end_time(self) -> float:
        return float(self.t[-1])


TargetFn = Callable[[Context, Mapping[str, Any]], dict[str, Any]]
#: target kind -> function(context, spec) -> {"value", "unit", "target", "met", ...}
TARGETS: dict[str, TargetFn] = {}


_target = registrar(TARGETS)


def _need(spec: Mapping[str, Any], key: str) -> Any:
    if key not in spec:
        raise ValueError(f"target {spec.get('name') or spec.get('kind')!r}: missing key {key!r}")
    return spec[key]


def _finite(x: float) -> float | None:
    """JSON has no inf/nan: ``None`` for them."""
    return float(x) if math.isfinite(x) else None


def _result(value: float | None, unit: str, target: str, met: bool, **extra: Any) -> dict:
    return {"value": value, "unit": unit, "target": target, "met": bool(met), **extra}


@_target("no_fall")
def _no_fall(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    return _result(ctx.fall_time, "s", "never falls", not ctx.fell,
                   shown="no fall" if not ctx.fell else f"fell at {ctx.fall_time:.3f} s")


@_target("drift")
def _drift(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    lim = float(_need(spec, "max"))
    x, y = (np.asarray(ctx.cols[BASE_Q_NAMES[n]]) for n in ("x", "y"))
    d = float(np.max(np.hypot(x - x[0], y - y[0])))
    return _result(d, "m", f"< {lim:g} m", d < lim and not ctx.fell,
                   final=float(np.hypot(x[-1] - x[0], y[-1] - y[0])))


@_target("distance")
def _distance(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    lim = float(_need(spec, "min"))
    x, y = (np.asarray(ctx.cols[BASE_Q_NAMES[n]]) for n in ("x", "y"))
    d = float(np.hypot(x[-1] - x[0], y[-1] - y[0]))
    return _result(d, "m", f"> {lim:g} m", d > lim and not ctx.fell)


@_target("lateral_drift")
def _lateral_drift(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    lim = float(_need(spec, "max"))
    y = np.asarray(ctx.cols[BASE_Q_NAMES["y"]])
    d = float(np.max(np.abs(y - y[0])))
    return _result(d, "m", f"< {lim:g} m", d < lim and not ctx.fell)


@_target("apex_band")
def _apex_band(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    tol, t0 = float(_need(spec, "tolerance")), float(spec.get("from", DEFAULT_SETTLE_TIME))
    ta, za = step_peak_heights(ctx.cols)
    za = za[ta >= t0]
    if len(za) < 2:
        return _result(None, "m", f"within +-{tol:g} m of the mean", False, apexes=len(za))
    mean = float(np.mean(za))
    dev = float(np.max(np.abs(za - mean)))
    return _result(dev, "m", f"within +-{tol:g} m of their mean", dev <= tol and not ctx.fell,
                   mean=mean, apexes=len(za), min=float(za.min()), max=float(za.max()))


@_target("stride_peak")
def _stride_peak(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    name, lim = str(_need(spec, "signal")), float(_need(spec, "max"))
    t0 = float(spec.get("from", DEFAULT_SETTLE_TIME))
    unit = SIGNAL_UNITS[name]
    mask = ctx.strides.inside(t0)
    if not mask.any():
        return _result(None, unit, f"< {lim:g} {unit}", False, strides=0)
    v = stride_values(ctx.t, signal(ctx.cols, name), ctx.strides, "peak")[mask]
    worst = float(np.max(v))
    return _result(worst, unit, f"< {lim:g} {unit}", worst < lim and not ctx.fell,
                   mean=float(np.mean(v)), strides=int(mask.sum()))


@_target("recovery")
def _recovery(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    name, reduce = str(_need(spec, "signal")), str(spec.get("reduce", "peak"))
    tol, lim = float(_need(spec, "tolerance")), float(_need(spec, "max_time"))
    unit = SIGNAL_UNITS[name]
    t_d = float(spec.get("time", ctx.disturbance_time))
    values = stride_values(ctx.t, signal(ctx.cols, name), ctx.strides, reduce)
    rec, level, worst = recovery_time(ctx.strides, values, t_d, tol,
                                      float(spec.get("pre_window", PRE_WINDOW)))
    ok = math.isfinite(rec) and rec <= lim and not ctx.fell
    # the band must be held for a while, not just by the last stride of the run
    ok = ok and ctx.end_time - (t_d + rec) >= 2 * float(np.median(ctx.strides.period))
    return _result(_finite(rec), "s", f"<= {lim:g} s (band +-{tol:g} {unit})", ok,
                   level=_finite(level), worst_deviation=_finite(worst), reduce=reduce,
                   signal=name, shown=(f"{rec:.2f} s" if math.isfinite(rec) else "never"))


@_target("tracking")
def _tracking(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    name, cmd_name = str(_need(spec, "signal")), str(_need(spec, "command"))
    tol = float(_need(spec, "tolerance"))
    unit = SIGNAL_UNITS[name]
    x = signal(ctx.cols, name)
    cmd = np.asarray(ctx.cols[cmd_name], dtype=float)
    values = stride_values(ctx.t, x, ctx.strides, "mean")
    cmd_mean = stride_values(ctx.t, cmd, ctx.strides, "mean")
    worst, n, windows = 0.0, 0, []
    for w in _need(spec, "windows"):
        lo = float(w[0])
        hi = float(w[1]) if len(w) > 1 else math.inf
        mask = ctx.strides.inside(lo, hi)
        err = np.abs(values[mask] - cmd_mean[mask])
        windows.append({"from": lo, "to": _finite(hi), "strides": int(mask.sum()),
                        "max_error": float(err.max()) if len(err) else None,
                        "mean": float(np.mean(values[mask])) if len(err) else None,
                        "command": float(np.mean(cmd_mean[mask])) if len(err) else None})
        if len(err):
            worst, n = max(worst, float(err.max())), n + len(err)
    ok = n > 0 and all(w["strides"] > 0 for w in windows) and worst <= tol and not ctx.fell
    return _result(worst if n else None, unit, f"within +-{tol:g} {unit} of {cmd_name}", ok,
                   strides=n, windows=windows)


@_target("heading_hold")
def _heading_hold(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    lim, t0 = float(_need(spec, "max_error_deg")), float(spec.get("from", 0.0))
    err = np.degrees(np.abs(_heading_error(ctx.cols)))[ctx.t >= t0]
    worst = float(err.max())
    return _result(worst, "deg", f"<= {lim:g} deg", worst <= lim and not ctx.fell)


@_target("turn")
def _turn(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    t_c = float(_need(spec, "command_time"))
    band, t_lim = float(_need(spec, "band_deg")), float(_need(spec, "max_settle_time"))
    os_lim = float(_need(spec, "max_overshoot_deg"))
    after = ctx.t >= t_c
    goal = f"settled (+-{band:g} deg) <= {t_lim:g} s, overshoot < {os_lim:g} deg"
    if not after.any():  # the run ended (fell) before the command
        return _result(None, "s", goal, False, shown="ended before the command")
    err = np.degrees(_heading_error(ctx.cols))[after]  # yaw - yaw_des
    t = ctx.t[after]
    yaw_des = np.asarray(ctx.cols["yaw_des"], dtype=float)[after]
    step = float(np.degrees(yaw_des[-1] - float(np.asarray(ctx.cols["yaw_des"])[0])))
    # overshoot: beyond the target in the direction of the turn
    overshoot = max(0.0, float(np.max(np.sign(step) * err)))
    out = np.flatnonzero(np.abs(err) > band)
    if len(out) == 0:
        settle = 0.0
    elif out[-1] + 1 >= len(t):
        settle = math.inf
    else:
        settle = float(t[out[-1] + 1] - t_c)
    ok = settle <= t_lim and overshoot < os_lim and not ctx.fell
    return _result(_finite(settle), "s", goal, ok, overshoot_deg=overshoot, step_deg=step,
                   shown=(f"{settle:.2f} s, overshoot {overshoot:.2f} deg"
                          if math.isfinite(settle) else "never settled"))


@_target("push")
def _push(ctx: Context, spec: Mapping[str, Any]) -> dict[str, Any]:
    lim = float(_need(spec, "min_impulse"))
    f = np.stack([np.asarray(ctx.cols[n], dtype=float) for n in F_EXT_NAMES])
    # the value set at a communication point acts over the following step
    dt = np.diff(ctx.t)
    impulse_vec = (f[:, :-1] * dt).sum(axis=1)
    impulse = float(np.linalg.norm(impulse_vec))
    active = np.flatnonzero(np.linalg.norm(f, axis=0) > 0)
    duration = float(ctx.t[active[-1] + 1] - ctx.t[active[0]]) if len(active) else 0.0
    peak = float(np.max(np.linalg.norm(f, axis=0)))
    ok = impulse >= lim - 1e-9 and not ctx.fell
    return _result(impulse, "N s", f"survived, impulse >= {lim:g} N s", ok,
                   peak_force=peak, duration=duration,
                   shown=f"{impulse:.1f} N s ({peak:.0f} N for {duration:.2f} s)"
                         + (", survived" if not ctx.fell else ", fell"))


@register_metric("targets")
def target_metrics(run, options: Mapping[str, Any]) -> dict[str, Any]:
    """Every target of the scenario, measured and judged (see the module docstring)."""
    s = run.summary or {}
    fall = s.get("fall") or {}
    return evaluate_targets(run.results, options, fell=bool(s.get("fell")),
                            fall_time=fall.get("time"))


def evaluate_targets(cols: Columns, options: Mapping[str, Any], fell: bool = False,
                     fall_time: float | None = None) -> dict[str, Any]:
    """:func:`target_metrics` on plain columns.

    Parameters
    ----------
    cols : mapping or structured array
        Recorded columns by FMI name.
    options : mapping
        The scenario's ``metric_options`` (``targets``, ``disturbance_time``).
    fell, fall_time : bool, float
        Whether and when (s) the fall monitor stopped the run.

    Returns
    -------
    dict
        ``{"all_met": bool, "targets": [{"name", "doc", "kind", "value", "unit", "target",
        "met", ...}, ...]}``.
    """
    t = np.asarray(cols["time"], dtype=float)
    ctx = Context(cols, t, fl_strides(cols), fell, fall_time,
                  float(options.get("disturbance_time", DEFAULT_DISTURBANCE_TIME)))
    specs = [{"kind": "no_fall", "name": "never falls",
              "doc": "the robot never falls (all scenarios)"}, *options.get("targets", [])]
    results = []
    for spec in specs:
        kind = spec.get("kind")
        name = str(spec.get("name", kind))
        fn = TARGETS.get(kind)
        entry = {"name": name, "kind": kind, "doc": str(spec.get("doc", ""))}
        if fn is None:
            entry.update(met=False, error=f"unknown target kind {kind!r}; known: "
                                          f"{', '.join(TARGETS)}")
        else:
            try:
                entry.update(fn(ctx, spec))
            except (KeyError, ValueError, IndexError) as exc:
                log.error("target %s: %s", name, exc)
                entry.update(met=False, error=f"{type(exc).__name__}: {exc}")
        results.append(entry)
    return {"all_met": all(r["met"] for r in results), "targets": results}


def format_value(entry: Mapping[str, Any]) -> str:
    """The measured value of one target as the table shows it."""
    if "error" in entry:
        return f"error: {entry['error']}"
    if "shown" in entry:
        return str(entry["shown"])
    v = entry.get("value")
    if v is None:
        return "n/a"
    return f"{v:.4g} {entry.get('unit', '')}".strip()


def format_targets(targets: Mapping[str, Any]) -> str:
    """A plain-text table of the targets (``quadcosim run --scenario`` prints it)."""
    rows = [("target", "measured", "goal", "met")]
    for e in targets.get("targets", []):
        rows.append((e["name"], format_value(e), str(e.get("target", "")),
                     "yes" if e.get("met") else "NO"))
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(f"all targets met: {'yes' if targets.get('all_met') else 'NO'}")
    return "\n".join(lines)
