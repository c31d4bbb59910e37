"""Interactive replay of runs in Exudyn's own OpenGL viewer (``quadcosim animate --viewer``).

The scene is one Exudyn ground object whose ``graphicsDataUserFunction`` returns the graphics of
the current frame (body brick, leg cylinders, foot spheres coloured by contact, force arrows) from
the same sampled kinematics as the headless renderer (:mod:`cosim.viz.scene`); no multibody
model is solved. The loop advances one frame per ``1/fps`` of wall time, keeps the view centred
on the first run's body (mouse rotation and zoom stay the user's), and ends when the window is
closed (or Escape / Q pressed), or after one pass with ``loop=False``.

Exudyn's renderer needs a display: GLFW aborts the whole process when it has none, so
:func:`display_problem` checks first and :func:`replay` raises :class:`NoDisplayError` instead.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import itertools
import logging
import os
import sys
import time as _time
from collections.abc import Sequence

import numpy as np
from quadcosim.cosim.viz.mpl_frames import (
    FOOT_CONTACT_COLOR,
    FOOT_SWING_COLOR,
    GRF_COLOR,
    LEG_COLOR,
    RUN_COLORS,
    RenderConfig,
)
from quadcosim.cosim.viz.scene import Frames, rotation_matrices
from quadcosim.params.contract import ATTITUDE, POSITION

log = logging.getLogger(__name__)

#: distance between the runs of the "side" layout, along world y (m)
SIDE_SPACING = 1.0
#: drawn radii (m)
LEG_RADIUS, FOOT_RADIUS, ARROW_RADIUS = 0.012, 0.02, 0.008
WINDOW_SIZE = (1024, 640)


class NoDisplayError(RuntimeError):
    """The viewer cannot open a window on this machine."""


def display_problem() -> str | None:
    """Why Exudyn's viewer cannot open a window here, or None if it can.

    On Linux (X11; Exudyn's GLFW build) the display named by ``DISPLAY`` must accept a
    connection; other platforms are assumed to have a desktop.
    """
    if not sys.platform.startswith("linux"):
        return None
    display = os.environ.get("DISPLAY")
    hint = "write a video instead (--out FILE.mp4 or FILE.gif)"
    if not display:
        wayland = " (only WAYLAND_DISPLAY is set; Exudyn's viewer needs X11 or XWayland)" \
            if os.environ.get("WAYLAND_DISPLAY") else ""
        return f"no display: DISPLAY is not set{wayland}; {hint}"
    lib = ctypes.util.find_library("X11")
    if lib is None:  # cannot probe; let GLFW try
        return None
    x11 = ctypes.CDLL(lib)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return f"cannot open display DISPLAY={display!r}; {hint}"
    x11.XCloseDisplay(handle)
    return None


def _rgba(color: str, alpha: float = 1.0) -> list[float]:
    from matplotlib.colors import to_rgb  # matplotlib only when the viewer draws

    return [*to_rgb(color), alpha]


def frame_graphics(runs: Sequence[Frames], k: int, offsets: np.ndarray,
                   force_scale: float) -> list:
    """Exudyn graphics data of frame ``k`` of every run.

    Parameters
    ----------
    runs : sequence of Frames
    k : int
        Frame index.
    offsets : ndarray, shape (len(runs), 3)
        World translation of each run's drawing (m).
    force_scale : float
        Arrow length per newton (m/N).
    """
    # Exudyn on first use: it is large, and only the viewer needs it
    from quadcosim.plant.exudyn_module import exudyn

    exudyn()
    import exudyn.graphics as gr

    out = []
    for i, (run, off) in enumerate(zip(runs, offsets, strict=True)):
        g = run.geometry
        R = rotation_matrices(run.q[k, ATTITUDE])
        body = gr.Brick(centerPoint=[0, 0, 0], size=[g.body_length, g.body_width,
                                                      g.body_height],
                        color=_rgba(RUN_COLORS[i % len(RUN_COLORS)]), addEdges=True)
        out.append(gr.Move(body, list(run.q[k, POSITION] + off), R.tolist()))
        for leg in range(run.legs.shape[1]):
            pts = run.legs[k, leg] + off
            for a, b in itertools.pairwise(pts):
                out.append(gr.Cylinder(pAxis=list(a), vAxis=list(b - a), radius=LEG_RADIUS,
                                       color=_rgba(LEG_COLOR), nTiles=12))
            color = FOOT_CONTACT_COLOR if run.contact[k, leg] else FOOT_SWING_COLOR
            out.append(gr.Sphere(point=list(pts[-1]), radius=FOOT_RADIUS, color=_rgba(color),
                                 nTiles=12))
            if run.grf is not None:
                f = run.grf[k, leg] * force_scale
                if np.linalg.norm(f) > 2 * ARROW_RADIUS:
                    out.append(gr.Arrow(pAxis=list(pts[-1]), vAxis=list(f),
                                        radius=ARROW_RADIUS, color=_rgba(GRF_COLOR)))
    return out


def replay(runs: Sequence[Frames], fps: float, layout: str = "side",
           force_scale: float = RenderConfig.force_scale, loop: bool = True) -> int:
    """Play the frames in Exudyn's viewer until its window is closed.

    Parameters
    ----------
    runs : sequence of Frames
        Sampled at the same frame times (:func:`cosim.viz.animate.sample_runs`).
    fps : float
        Frames per second of wall time.
    layout : {"side", "overlay"}
        "side": run ``i`` is drawn shifted by ``i * SIDE_SPACING`` along world y.
    force_scale : float
        Arrow length per newton (m/N).
    loop : bool
        Start over after the last frame; False: close after one pass.

    Returns
    -------
    int
        Frames shown.

    Raises
    ------
    NoDisplayError
        No display (checked before Exudyn is asked to open a window).
    """
    problem = display_problem()
    if problem:
        raise NoDisplayError(problem)
    # Exudyn on first use: it is large, and only the viewer needs it
    from quadcosim.plant.exudyn_module import exudyn

    exu = exudyn()
    import exudyn.graphics as gr
    from exudyn.itemInterface import ObjectGround, VObjectGround

    runs = list(runs)
    n = len(runs[0])
    offsets = np.zeros((len(runs), 3))
    if layout == "side":
        offsets[:, 1] = -SIDE_SPACING * np.arange(len(runs))
    state = {"k": 0}

    def draw(mbs, item_number):
        return frame_graphics(runs, state["k"], offsets, force_scale)

    centres = np.concatenate([r.body_center + o for r, o in zip(runs, offsets, strict=True)])
    lo, hi = centres[:, :2].min(axis=0) - 1.0, centres[:, :2].max(axis=0) + 1.0
    size = float(max(hi - lo))
    middle = (lo + hi) / 2
    step = 0.1
    ground = gr.CheckerBoard(point=[middle[0], middle[1], 0.0], size=size,
                             nTiles=max(2, round(size / step)))
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    mbs.AddObject(ObjectGround(visualization=VObjectGround(graphicsData=[ground],
                                                           graphicsDataUserFunction=draw)))
    mbs.Assemble()
    vs = SC.visualizationSettings
    vs.view0.window.renderWindowSize = list(WINDOW_SIZE)
    vs.view0.scene.drawCoordinateSystem = 0
    vs.view0.scene.drawWorldBasis = False
    vs.general.graphicsUpdateInterval = 0.5 / fps
    SC.renderer.Start()
    try:
        SC.renderer.SetModelView(zoom=1.0, rotationVector=[-1.1, 0.0, -0.5],
                                 centerPoint=list(runs[0].body_center[0]))
        shown = 0
        period = 1.0 / fps
        while True:
            k = state["k"]
            tic = _time.perf_counter()
            mbs.systemData.SetTime(float(runs[0].time[k]), exu.ConfigurationType.Visualization)
            view = SC.renderer.GetState()
            view["centerPoint"] = [float(c) for c in runs[0].body_center[k]]
            SC.renderer.SetState(view)
            SC.renderer.SendRedrawSignal()
            shown += 1
            SC.renderer.DoIdleTasks(waitSeconds=max(0.0, period - (_time.perf_counter() - tic)),
                                    printPauseMessage=False)
            if mbs.GetRenderEngineStopFlag() or not SC.renderer.IsActive():
                break
            if k + 1 == n and not loop:
                break
            state["k"] = (k + 1) % n
    finally:
        SC.renderer.Stop()
    log.info("viewer: showed %d frame(s)", shown)
    return shown
