"""Headless frames of the robot: matplotlib's 3D axes on the Agg canvas (no display, no pyplot).

:class:`FrameRenderer` draws one or more runs (:class:`cosim.viz.scene.Frames`) into RGB
images of a fixed size: the body box (shaded by a fixed light, one colour per run), the legs as
hip, thigh and shank segments, the feet (filled red in contact, white in swing), the ground
reaction forces as green arrows from the feet, the ground with a grid fixed to the world (so it
slides by as the camera follows the body), and per panel the run's label and the time stamp.

Layouts: ``"side"`` puts each run in its own panel (side by side, each camera following its own
robot); ``"overlay"`` draws all runs in one panel (the camera follows the first).

mplot3d sorts only within one artist, so the renderer orders the artists itself each frame
(painter's algorithm): the ground first, then the body and each leg from far to near as seen from
the camera. :meth:`FrameRenderer.project` maps world points to pixels with the same transforms
that drew the frame (used by the tests).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from quadcosim.cosim.viz.scene import BOX_FACES, BOX_NORMALS, Frames, rotation_matrices
from quadcosim.params.contract import ATTITUDE, N_LEGS, POSITION

#: body colours of the runs, in order (no green or red: those mean force and contact)
RUN_COLORS: tuple[str, ...] = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#7f7f7f")
LEG_COLOR = "#3a3a3a"
FOOT_CONTACT_COLOR = "#d62728"
FOOT_SWING_COLOR = "#ffffff"
GRF_COLOR = "#2ca02c"
GROUND_COLOR = "#eceff1"
GRID_COLOR = "#c3c8cc"
SHADOW_COLOR = "#cfd3d6"
TEXT_COLOR = "#000000"
#: colours that must survive a reduction to a small palette (GIF)
KEY_COLORS: tuple[str, ...] = (*RUN_COLORS, LEG_COLOR, FOOT_CONTACT_COLOR, FOOT_SWING_COLOR,
                               GRF_COLOR, GROUND_COLOR, GRID_COLOR, SHADOW_COLOR, TEXT_COLOR)
#: direction towards the light that shades the body faces, world frame
LIGHT = np.array([0.35, -0.55, 1.0]) / np.linalg.norm([0.35, -0.55, 1.0])
#: frame height (px) at which line widths, marker and font sizes have their nominal values (pt)
NOMINAL_HEIGHT = 360.0
LEG_WIDTH, ARROW_WIDTH, EDGE_WIDTH, GRID_WIDTH = 3.0, 1.6, 0.6, 0.7
FOOT_SIZE = 5.0
FONT_SIZE, MIN_FONT_SIZE = 9.0, 4.0
#: forces drawn shorter than this are left out (m)
MIN_ARROW = 1e-3
DPI = 100.0
LAYOUTS = ("side", "overlay")
#: half side of the drawn ground square, in camera radii
GROUND_EXTENT = 2.0
#: mplot3d zoom of the box (1 leaves a wide margin around the shown volume)
ZOOM = 1.4


@dataclass(frozen=True)
class Camera:
    """Where the frames look from.

    Attributes
    ----------
    azim, elev : float
        Azimuth and elevation of the viewer (deg), matplotlib's convention: azim -90 looks
        along +y, elev 90 looks straight down.
    radius : float
        Half the side of the square of ground shown around the centre (m).
    height : float
        Height of the shown volume above the ground (m).
    follow : bool
        True: the centre is the body CoG (x, y) of each frame (of the panel's first run);
        False: ``center``.
    center : (float, float) or None
        Fixed centre (x, y), world frame (m); None: the mean body position over the frames.
    projection : {"persp", "ortho"}
    """

    azim: float = -60.0
    elev: float = 20.0
    radius: float = 0.6
    height: float = 0.5
    follow: bool = True
    center: tuple[float, float] | None = None
    projection: str = "persp"

    def __post_init__(self) -> None:
        if not (self.radius > 0 and self.height > 0):
            raise ValueError(f"camera radius {self.radius} m, height {self.height} m: "
                             "both must be > 0")
        if self.projection not in ("persp", "ortho"):
            raise ValueError(f"camera projection {self.projection!r}: expected 'persp' or "
                             "'ortho'")

    @property
    def eye(self) -> np.ndarray:
        """Unit vector from the scene towards the viewer, world frame."""
        az, el = np.radians(self.azim), np.radians(self.elev)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


@dataclass(frozen=True)
class RenderConfig:
    """What every frame looks like.

    Attributes
    ----------
    width, height : int
        Frame size (px), all panels together.
    layout : {"side", "overlay"}
    camera : Camera
    force_scale : float
        Length of a ground-reaction-force arrow per newton (m/N).
    grid_step : float
        Spacing of the ground grid (m).
    """

    width: int = 640
    height: int = 480
    layout: str = "side"
    camera: Camera = Camera()
    force_scale: float = 1.5e-3
    grid_step: float = 0.1

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError(f"frame size {self.width}x{self.height} px: expected at least "
                             "16x16")
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout {self.layout!r}: expected one of {LAYOUTS}")
        if not self.force_scale >= 0 or not self.grid_step > 0:
            raise ValueError(f"force scale {self.force_scale} m/N must be >= 0, grid step "
                             f"{self.grid_step} m > 0")


def _rgb(color: str) -> np.ndarray:
    from matplotlib.colors import to_rgb  # matplotlib only when drawing (see FrameRenderer)

    return np.array(to_rgb(color))


class _Robot:
    """The artists of one run in one panel."""

    def __init__(self, ax, frames: Frames, color: str, scale: float) -> None:
        # matplotlib only when drawing (see FrameRenderer)
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

        self.frames = frames
        self.rgb = _rgb(color)
        self.shadow = Poly3DCollection([np.zeros((4, 3))], facecolors=SHADOW_COLOR,
                                       edgecolors="none", zorder=1.5)
        ax.add_collection3d(self.shadow, autolim=False)
        zeros = np.zeros((6, 4, 3))
        self.body = Poly3DCollection(list(zeros), linewidths=EDGE_WIDTH * scale,
                                     edgecolors=tuple(0.45 * self.rgb))
        ax.add_collection3d(self.body, autolim=False)
        seg = [np.zeros((2, 3))]
        self.legs = [Line3DCollection(seg * 3, colors=LEG_COLOR, linewidths=LEG_WIDTH * scale,
                                      capstyle="round") for _ in range(N_LEGS)]
        self.arrows = [Line3DCollection(seg * 3, colors=GRF_COLOR, linewidths=ARROW_WIDTH * scale)
                       for _ in range(N_LEGS)]
        for artist in (*self.legs, *self.arrows):
            ax.add_collection3d(artist, autolim=False)
        self.feet = [ax.plot([0], [0], [0], ls="none", marker="o", ms=FOOT_SIZE * scale,
                             mec=LEG_COLOR, mew=0.8 * scale)[0] for _ in range(N_LEGS)]

    def update(self, k: int, eye: np.ndarray, force_scale: float, rank) -> None:
        """Show frame ``k``; ``rank(point)`` gives the draw order of an item at a point."""
        f = self.frames
        corners = f.corners[k]
        shadow = corners[BOX_FACES[4]].copy()  # bottom face, dropped on the ground
        shadow[:, 2] = f.terrain.heights(shadow[:, 0], shadow[:, 1]) + 2e-4
        self.shadow.set_verts([shadow])
        self.body.set_verts(list(corners[BOX_FACES]))
        normals = BOX_NORMALS @ rotation_matrices(f.q[k, ATTITUDE]).T
        shade = 0.55 + 0.45 * np.clip(normals @ LIGHT, 0.0, 1.0)
        self.body.set_facecolor(np.clip(shade[:, None] * self.rgb, 0, 1))
        self.body.set_zorder(rank(f.q[k, POSITION]))
        for leg in range(N_LEGS):
            pts = f.legs[k, leg]
            z = rank(pts[:3].mean(axis=0))
            self.legs[leg].set_segments([pts[0:2], pts[1:3], pts[2:4]])
            self.legs[leg].set_zorder(z)
            foot = pts[3]
            marker = self.feet[leg]
            marker.set_data_3d([foot[0]], [foot[1]], [foot[2]])
            marker.set_markerfacecolor(FOOT_CONTACT_COLOR if f.contact[k, leg]
                                       else FOOT_SWING_COLOR)
            marker.set_zorder(z + 0.2)
            arrow = self.arrows[leg]
            force = None if f.grf is None else f.grf[k, leg] * force_scale
            if force is None or np.linalg.norm(force) < MIN_ARROW:
                arrow.set_visible(False)
                continue
            arrow.set_visible(True)
            arrow.set_segments(_arrow_segments(foot, force, eye))
            arrow.set_zorder(z + 0.1)


def _arrow_segments(start: np.ndarray, vec: np.ndarray, eye: np.ndarray) -> list[np.ndarray]:
    """Shaft and a two-stroke head of an arrow from ``start`` along ``vec`` (world, m)."""
    length = float(np.linalg.norm(vec))
    u = vec / length
    side = np.cross(u, eye)
    if np.linalg.norm(side) < 1e-6:  # arrow along the line of sight
        side = np.cross(u, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    tip = start + vec
    head = min(0.3 * length, 0.03)
    back = tip - head * u
    return [np.array([start, tip]), np.array([tip, back + 0.5 * head * side]),
            np.array([tip, back - 0.5 * head * side])]


class FrameRenderer:
    """Draws frames of one or more runs, all of the same length, into RGB arrays.

    Parameters
    ----------
    runs : sequence of Frames
        The runs, sampled at the same frame times.
    config : RenderConfig

    Examples
    --------
    >>> renderer = FrameRenderer([frames], RenderConfig(width=320, height=240))
    >>> image = renderer.render(0)   # ndarray, shape (240, 320, 3), uint8
    """

    def __init__(self, runs: Sequence[Frames], config: RenderConfig) -> None:
        # matplotlib on first use: the CLI imports this module for its options (--help)
        import mpl_toolkits.mplot3d  # noqa: F401  (registers the "3d" projection)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        runs = list(runs)
        if not runs:
            raise ValueError("no run to draw")
        if len({len(r) for r in runs}) != 1:
            raise ValueError("the runs must be sampled at the same frame times")
        self.runs = runs
        self.config = config
        self.n_frames = len(runs[0])
        self.fig = Figure(figsize=(config.width / DPI, config.height / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.fig)
        groups = [[r] for r in runs] if config.layout == "side" else [runs]
        scale = config.height / NOMINAL_HEIGHT
        self._fontsize = max(MIN_FONT_SIZE, FONT_SIZE * scale)
        self.panels: list[_Panel] = []
        for i, group in enumerate(groups):
            rect = (i / len(groups), 0.0, 1.0 / len(groups), 1.0)
            first_color = i if config.layout == "side" else 0
            self.panels.append(_Panel(self.fig, rect, group, config, scale, self._fontsize,
                                      first_color))
        self._drawn: int | None = None

    def render(self, k: int) -> np.ndarray:
        """Frame ``k`` as an RGB image, shape (height, width, 3), uint8."""
        if not 0 <= k < self.n_frames:
            raise IndexError(f"frame {k} of {self.n_frames}")
        for panel in self.panels:
            panel.update(k)
        self.canvas.draw()
        self._drawn = k
        rgba = np.asarray(self.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[..., :3])

    def project(self, points: np.ndarray, panel: int = 0) -> np.ndarray:
        """Pixel positions of world points in the last rendered frame.

        Parameters
        ----------
        points : ndarray, shape (n, 3)
            World frame (m).
        panel : int
            Panel index (runs in the "side" layout).

        Returns
        -------
        ndarray, shape (n, 2)
            (column, row) in pixels, origin at the top left of the image.
        """
        from mpl_toolkits.mplot3d import proj3d  # matplotlib only when drawing

        if self._drawn is None:
            raise RuntimeError("project() needs a rendered frame; call render() first")
        ax = self.panels[panel].ax
        p = np.atleast_2d(np.asarray(points, dtype=float))
        xs, ys, _ = proj3d.proj_transform(p[:, 0], p[:, 1], p[:, 2], ax.get_proj())
        disp = ax.transData.transform(np.column_stack([xs, ys]))
        return np.column_stack([disp[:, 0], self.config.height - disp[:, 1]])

    def close(self) -> None:
        """Release the figure."""
        self.fig.clear()


class _Panel:
    """One 3D axes: ground, robots, text."""

    def __init__(self, fig, rect, runs: list[Frames], config: RenderConfig, scale: float,
                 fontsize: float, first_color: int) -> None:
        # matplotlib only when drawing (see FrameRenderer)
        from matplotlib.transforms import Bbox, BboxTransformTo, TransformedBbox
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

        cam = config.camera
        self.config, self.runs = config, runs
        ax = fig.add_axes(rect, projection="3d")
        ax.set_axis_off()
        ax.computed_zorder = False
        ax.view_init(elev=cam.elev, azim=cam.azim)
        ax.set_proj_type(cam.projection)
        ax.set_box_aspect((2 * cam.radius, 2 * cam.radius, cam.height), zoom=ZOOM)
        self.ax = ax
        self.ground = Poly3DCollection([np.zeros((4, 3))], facecolors=GROUND_COLOR,
                                       edgecolors="none", zorder=0)
        self.terrain = runs[0].terrain  # the panel's first run's ground
        self.grid = Line3DCollection([np.zeros((2, 3))], colors=GRID_COLOR,
                                     linewidths=GRID_WIDTH * scale, zorder=1)
        ax.add_collection3d(self.ground, autolim=False)
        ax.add_collection3d(self.grid, autolim=False)
        colors = [RUN_COLORS[(first_color + i) % len(RUN_COLORS)] for i in range(len(runs))]
        self.robots = [_Robot(ax, r, c, scale) for r, c in zip(runs, colors, strict=True)]
        # clip to the panel, not to the (aspect-shrunk) axes box: the ground fills the panel
        clip = TransformedBbox(Bbox.from_bounds(*rect), fig.transFigure)
        for artist in (*ax.collections, *ax.lines):
            artist.set_clip_path(None)
            artist.set_clip_box(clip)
        # text in panel coordinates (the axes box itself is shrunk to the box aspect)
        panel = BboxTransformTo(TransformedBbox(Bbox.from_bounds(*rect), fig.transFigure))
        pad = 0.3 * fontsize * DPI / 72.0  # px
        line = 1.3 * fontsize * DPI / 72.0 / config.height  # text line height, panel fraction
        x_pad, y_pad = pad / (rect[2] * config.width), pad / config.height
        self.labels = [fig.text(x_pad, 1 - y_pad - line * i, "", transform=panel, ha="left",
                                va="top", fontsize=fontsize, color=c)
                       for i, c in enumerate(colors)]
        self.clock = fig.text(1 - x_pad, y_pad, "", transform=panel, ha="right", va="bottom",
                              fontsize=fontsize, color=TEXT_COLOR)
        if cam.follow:
            self._fixed = None
        elif cam.center is not None:
            self._fixed = np.asarray(cam.center, dtype=float)
        else:
            self._fixed = runs[0].body_center[:, :2].mean(axis=0)

    def update(self, k: int) -> None:
        cam, cfg = self.config.camera, self.config
        cx, cy = self.runs[0].body_center[k, :2] if self._fixed is None else self._fixed
        r = cam.radius
        self.ax.set_xlim(cx - r, cx + r)
        self.ax.set_ylim(cy - r, cy + r)
        self.ax.set_zlim(0.0, cam.height)
        g = GROUND_EXTENT * r  # the ground reaches past the limits, the panel clips it
        if self.terrain.flat:
            self.ground.set_verts([np.array([[cx - g, cy - g, 0], [cx + g, cy - g, 0],
                                             [cx + g, cy + g, 0], [cx - g, cy + g, 0]])])
            self.grid.set_segments(_grid_segments(cx, cy, g, cfg.grid_step))
        else:
            quads, shade = _terrain_mesh(self.terrain, cx, cy, g)
            self.ground.set_verts(quads)
            self.ground.set_facecolors(shade)
            self.grid.set_segments(_on_terrain(self.terrain,
                                               _grid_segments(cx, cy, g, cfg.grid_step)))
        eye = cam.eye
        centre = np.array([cx, cy, 0.0])

        def rank(point: np.ndarray) -> float:
            # nearer items get a higher zorder, above the ground (0), grid (1), shadows (1.5)
            return max(3.0, 20.0 + 10.0 * float(np.dot(np.asarray(point) - centre, eye)) / r)

        for robot in self.robots:
            robot.update(k, eye, cfg.force_scale, rank)
        t = self.runs[0].time[k]
        self.clock.set_text(f"t = {t:.2f} s")
        for text, run in zip(self.labels, self.runs, strict=True):
            text.set_text(run.label + ("  (ended)" if run.ended[k] else ""))


#: spacing of the drawn terrain mesh (m) and of the points grid lines follow it by
TERRAIN_MESH = 0.04


def _terrain_mesh(terrain, cx: float, cy: float, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Quads of the terrain's height field around (cx, cy) and their shaded RGBA colours."""
    from matplotlib.colors import to_rgba  # matplotlib only when drawing

    n = int(np.ceil(2 * r / TERRAIN_MESH))
    xs = np.linspace(cx - r, cx + r, n + 1)
    ys = np.linspace(cy - r, cy + r, n + 1)
    gx, gy = np.meshgrid(xs, ys)
    gz = terrain.heights(gx, gy)
    pts = np.stack([gx, gy, gz], axis=-1)
    quads = np.stack([pts[:-1, :-1], pts[:-1, 1:], pts[1:, 1:], pts[1:, :-1]], axis=2)
    normal = np.cross(quads[:, :, 1] - quads[:, :, 0], quads[:, :, 3] - quads[:, :, 0])
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    light = 0.55 + 0.45 * np.clip(normal @ LIGHT, 0.0, 1.0) / LIGHT[2]  # level: 1
    base = np.array(to_rgba(GROUND_COLOR))
    colors = np.empty((n, n, 4))
    colors[..., :3] = np.clip(base[:3] * light[..., None], 0.0, 1.0)
    colors[..., 3] = 1.0
    return quads.reshape(-1, 4, 3), colors.reshape(-1, 4)


def _on_terrain(terrain, segments: np.ndarray) -> np.ndarray:
    """Straight ground segments broken into pieces that follow the terrain's heights."""
    pieces = []
    for a, b in segments:
        k = max(1, int(np.ceil(np.linalg.norm(b[:2] - a[:2]) / TERRAIN_MESH)))
        s = np.linspace(0.0, 1.0, k + 1)[:, None]
        p = a + s * (b - a)
        p[:, 2] = terrain.heights(p[:, 0], p[:, 1]) + 1e-4  # just above the mesh
        pieces.extend(np.stack([p[:-1], p[1:]], axis=1))
    return np.array(pieces)


def _grid_segments(cx: float, cy: float, r: float, step: float) -> np.ndarray:
    """Grid lines on the ground at multiples of ``step`` within the square around (cx, cy)."""
    xs = np.arange(np.ceil((cx - r) / step), np.floor((cx + r) / step) + 1) * step
    ys = np.arange(np.ceil((cy - r) / step), np.floor((cy + r) / step) + 1) * step
    along_y = [[(x, cy - r, 0.0), (x, cy + r, 0.0)] for x in xs]
    along_x = [[(cx - r, y, 0.0), (cx + r, y, 0.0)] for y in ys]
    return np.array(along_y + along_x)
