"""``quadcosim animate``: a video (MP4 or GIF) of one or more runs, or a replay in Exudyn's viewer.

The pipeline, each stage plain and testable on its own:

1. :func:`load_tracks` reads each run folder's ``results.csv``
   (:func:`cosim.results.reading.read_run`) into a :class:`~cosim.viz.scene.Track` (time, q,
   contact, grf, the geometry it ran with);
2. :func:`cosim.viz.scene.sample` resamples every run at the frame times (frame ``k`` shows
   simulation time ``start + k speed / fps``) and runs the drawing kinematics;
3. :class:`cosim.viz.mpl_frames.FrameRenderer` draws each frame headless (matplotlib, Agg);
4. a writer from :data:`WRITERS`, chosen by the output's extension, encodes the frames: GIF with
   Pillow, MP4 (H.264) with PyAV. The file appears only when it is complete.

``--viewer`` skips 3 and 4 and replays the sampled frames in Exudyn's OpenGL window
(:mod:`cosim.viz.exudyn_viewer`), which needs a display.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from pathlib import Path

import numpy as np
from PIL import Image
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.viz.exudyn_viewer import replay
from quadcosim.cosim.viz.mpl_frames import KEY_COLORS, LAYOUTS, Camera, FrameRenderer, RenderConfig
from quadcosim.cosim.viz.progress import ProgressBar
from quadcosim.cosim.viz.scene import AnimateError, Frames, Track, frame_times, load_track, sample

log = logging.getLogger(__name__)

#: default frames per second of a video (a GIF stores frame durations in 10 ms units: 25 fps
#: is exact)
DEFAULT_FPS = 25.0


# ------------------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class AnimationConfig:
    """How a run becomes a video.

    Attributes
    ----------
    fps : float
        Frames per second of the video.
    speed : float
        Simulated seconds per second of video (0.25: four times slower than real time).
    start, end : float or None
        Simulation time range shown (s); None: from the runs' common start to the end of the
        longest run (shorter runs hold their last state, marked "ended").
    render : RenderConfig
        Frame size, layout, camera, force scale.
    progress : bool
        Draw a progress bar on stderr.
    """

    fps: float = DEFAULT_FPS
    speed: float = 1.0
    start: float | None = None
    end: float | None = None
    render: RenderConfig = field(default_factory=RenderConfig)
    progress: bool = False

    def __post_init__(self) -> None:
        if not self.fps > 0:
            raise AnimateError(f"fps {self.fps}: expected > 0")
        if not self.speed > 0:
            raise AnimateError(f"speed {self.speed}: expected > 0")


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate` wrote: the file, its frame count and size (px), the time range (s)."""

    path: Path
    frames: int
    width: int
    height: int
    start: float
    end: float


# ------------------------------------------------------------------------------ runs
def load_tracks(run_dirs: Sequence[str | Path]) -> list[Track]:
    """Read the run folders (or their ``results.csv``).

    Raises
    ------
    FileNotFoundError
        A folder that does not exist or has no ``results.csv``.
    AnimateError
        A ``results.csv`` without the columns an animation needs.
    """
    if not run_dirs:
        raise AnimateError("no run folder given")
    tracks = []
    for d in run_dirs:
        path = Path(d)
        if not path.exists():
            raise FileNotFoundError(f"run folder {path} does not exist")
        tracks.append(load_track(read_run(path)))
    labels = [t.label for t in tracks]
    if len(set(labels)) < len(labels):  # the same configuration twice: name them by folder
        tracks = [replace(t, label=f"{t.label} ({Path(d).name})")
                  for t, d in zip(tracks, run_dirs, strict=True)]
    return tracks


def time_range(tracks: Sequence[Track], start: float | None,
               end: float | None) -> tuple[float, float]:
    """The shown range ``(start, end)`` (s): defaults, then checked against the recorded times."""
    first = max(t.start for t in tracks)
    last = max(t.end for t in tracks)
    t0 = first if start is None else float(start)
    t1 = last if end is None else min(float(end), last)
    if not first - 1e-12 <= t0 <= last:
        raise AnimateError(f"start {t0:g} s is outside the recorded times "
                           f"[{first:g}, {last:g}] s")
    if t1 < t0:
        raise AnimateError(f"end {t1:g} s is before start {t0:g} s")
    return t0, t1


def sample_runs(tracks: Sequence[Track], config: AnimationConfig) -> list[Frames]:
    """Every run at the frame times of ``config`` (see :func:`frame_times`)."""
    t0, t1 = time_range(tracks, config.start, config.end)
    times = frame_times(t0, t1, config.fps, config.speed)
    return [sample(t, times) for t in tracks]


# ------------------------------------------------------------------------------ writers
class _Writer:
    """Encodes RGB frames of one size into a file, written under a temporary name first."""

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        self.path, self.width, self.height, self.fps = Path(path), width, height, fps
        self.tmp = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix}")
        self.count = 0

    def write(self, frame: np.ndarray) -> None:
        if frame.shape != (self.height, self.width, 3) or frame.dtype != np.uint8:
            raise ValueError(f"frame {self.count}: expected uint8 ({self.height}, {self.width}, "
                             f"3), got {frame.dtype} {frame.shape}")
        self._write(frame)
        self.count += 1

    def finish(self) -> None:
        """Complete the file and move it to its name."""
        self._finish()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        """Drop the partial file."""
        self.tmp.unlink(missing_ok=True)

    def _write(self, frame: np.ndarray) -> None:
        raise NotImplementedError

    def _finish(self) -> None:
        raise NotImplementedError


class GifWriter(_Writer):
    """Animated GIF with Pillow, looping forever.

    All frames share one palette, no dithering: the renderer's named colours
    (:data:`cosim.viz.mpl_frames.KEY_COLORS`, so a small red foot is never lost) plus the first
    frame's most frequent colours, ``COLORS`` in all. The drawing has few colours; a shared
    palette keeps unchanged pixels identical from frame to frame, which makes the file about a
    quarter smaller than a palette per frame. GIF frame durations
    are whole centiseconds; a frame rate whose period is not a multiple of 10 ms plays slightly
    off (logged).
    """

    COLORS = 64

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        super().__init__(path, width, height, fps)
        self._frames: list = []
        self._palette = None
        period = 1000.0 / fps
        if abs(period / 10.0 - round(period / 10.0)) > 1e-6:
            log.warning("GIF: %.4g fps is a frame period of %.4g ms; GIF stores 10 ms units, "
                        "so it plays at %.4g fps", fps, period,
                        1000.0 / max(10.0, 10.0 * round(period / 10.0)))

    def _write(self, frame: np.ndarray) -> None:
        img = Image.fromarray(frame)
        if self._palette is None:
            self._palette = _gif_palette(img, self.COLORS)
        self._frames.append(img.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def _finish(self) -> None:
        if not self._frames:
            raise AnimateError("no frame to write")
        first, *rest = self._frames
        first.save(self.tmp, format="GIF", save_all=True, append_images=rest,
                   duration=1000.0 / self.fps, loop=0)


def _gif_palette(first, colors: int):
    """A palette image: the renderer's named colours, then the most frequent ones of ``first``."""
    from matplotlib.colors import to_rgb  # matplotlib only when writing (see mpl_frames)

    named = [round(255 * c) for name in KEY_COLORS for c in to_rgb(name)]
    n_free = colors - len(KEY_COLORS)
    frequent = first.quantize(n_free, method=Image.Quantize.MEDIANCUT,
                              dither=Image.Dither.NONE).getpalette()[:3 * n_free]
    palette = Image.new("P", (1, 1))
    palette.putpalette(named + frequent)
    return palette


class Mp4Writer(_Writer):
    """MP4 (H.264, yuv420p: plays in browsers and players) with PyAV, streamed frame by frame."""

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        if width % 2 or height % 2:
            raise AnimateError(f"frame size {width}x{height} px: an MP4 (H.264, yuv420p) needs "
                               "an even width and height")
        try:  # PyAV (FFmpeg's libraries) only when writing an MP4
            import av
        except ImportError:  # pragma: no cover - av is a declared dependency
            raise AnimateError("writing MP4 needs PyAV ('pip install av'); or write a .gif")\
                from None
        super().__init__(path, width, height, fps)
        self._av = av
        self._container = av.open(str(self.tmp), mode="w", format="mp4")
        codec = "libx264" if "libx264" in av.codecs_available else "mpeg4"
        self._stream = self._container.add_stream(codec, rate=Fraction(fps).limit_denominator(
            1000))
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = "yuv420p"
        if codec == "libx264":
            self._stream.options = {"crf": "23", "preset": "medium"}

    def _write(self, frame: np.ndarray) -> None:
        vf = self._av.VideoFrame.from_ndarray(frame, format="rgb24")
        for packet in self._stream.encode(vf):
            self._container.mux(packet)

    def _finish(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()

    def abort(self) -> None:
        try:
            self._container.close()
        finally:
            super().abort()


#: output extension -> writer
WRITERS: dict[str, type[_Writer]] = {".gif": GifWriter, ".mp4": Mp4Writer}


def writer_for(path: str | Path) -> type[_Writer]:
    """The writer class for an output file, by its extension.

    Raises
    ------
    AnimateError
        An extension without a writer.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in WRITERS:
        raise AnimateError(f"{path}: unsupported output extension {suffix or '(none)'!r}; "
                           f"expected one of {', '.join(sorted(WRITERS))}")
    return WRITERS[suffix]


# ------------------------------------------------------------------------------ progress
def frame_progress(bar: ProgressBar, total: int) -> Callable[[int], None]:
    """``progress(done)`` for :func:`animate`: ``bar`` with the text ``frame k/n  r frames/s``."""

    def progress(done: int) -> None:
        rate = done / max(bar.elapsed, 1e-9)
        bar.update(done / max(total, 1), f"frame {done}/{total}  {rate:5.1f} frames/s")

    return progress


# ------------------------------------------------------------------------------ driver
def render_frames(runs: Sequence[Frames], config: RenderConfig) -> Iterable[np.ndarray]:
    """The frames of ``runs`` as RGB arrays, shape (height, width, 3), uint8, one at a time."""
    renderer = FrameRenderer(runs, config)
    try:
        for k in range(renderer.n_frames):
            yield renderer.render(k)
    finally:
        renderer.close()


def animate(run_dirs: Sequence[str | Path], out: str | Path,
            config: AnimationConfig | None = None,
            progress: Callable[[int], None] | None = None) -> AnimationResult:
    """Write a video of the runs in ``run_dirs`` to ``out`` (``.mp4`` or ``.gif``).

    Parameters
    ----------
    run_dirs : sequence of path
        Run folders (several: side by side or overlaid, ``config.render.layout``).
    out : path
        Output file; its extension chooses the format (:data:`WRITERS`).
    config : AnimationConfig, optional
    progress : callable, optional
        Called with the number of frames written so far (overrides ``config.progress``).

    Raises
    ------
    FileNotFoundError
        A run folder or its ``results.csv`` is missing.
    AnimateError
        Bad columns, options or output extension; checked before any frame is drawn.
    """
    config = config or AnimationConfig()
    out = Path(out)
    writer_cls = writer_for(out)
    runs = sample_runs(load_tracks(run_dirs), config)
    n = len(runs[0])
    rc = config.render
    if not out.parent.exists():
        out.parent.mkdir(parents=True)
    bar = None
    if progress is None and config.progress:
        bar = ProgressBar()
        progress = frame_progress(bar, n)
    writer = writer_cls(out, rc.width, rc.height, config.fps)
    log.info("animate: %d frame(s) of %dx%d px at %g fps, t = %g..%g s, %s", n, rc.width,
             rc.height, config.fps, runs[0].time[0], runs[0].time[-1], out)
    try:
        for frame in render_frames(runs, rc):
            writer.write(frame)
            if progress:
                progress(writer.count)
        writer.finish()
    except BaseException:
        writer.abort()
        raise
    finally:
        if bar:
            bar.done()
    return AnimationResult(out, n, rc.width, rc.height, float(runs[0].time[0]),
                           float(runs[0].time[-1]))


# ------------------------------------------------------------------------------ CLI
def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        if not sep:
            raise ValueError
        return int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, "
                                         "e.g. 640x480") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``quadcosim animate``."""
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR",
                   help="run folders (several: side by side, or --layout overlay)")
    p.add_argument("--out", type=Path, metavar="FILE",
                   help=f"video file: {' or '.join(sorted(WRITERS))} (not needed with --viewer)")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS,
                   help=f"frames per second of the video (default {DEFAULT_FPS:g})")
    p.add_argument("--size", type=_size, default=(640, 480), metavar="WxH",
                   help="frame size in pixels, all panels together (default 640x480)")
    p.add_argument("--start", type=float, metavar="S", help="first simulation time shown (s)")
    p.add_argument("--end", type=float, metavar="S", help="last simulation time shown (s)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="simulated seconds per second of video (default 1: real time; "
                        "0.25: four times slower)")
    p.add_argument("--layout", choices=LAYOUTS, default="side",
                   help="several runs: one panel each (side) or all in one (overlay)")
    p.add_argument("--camera", choices=("follow", "fixed"), default="follow",
                   help="follow the body, or look at the mean body position (default follow)")
    p.add_argument("--azim", type=float, default=Camera.azim,
                   help=f"camera azimuth (deg, default {Camera.azim:g})")
    p.add_argument("--elev", type=float, default=Camera.elev,
                   help=f"camera elevation (deg, default {Camera.elev:g})")
    p.add_argument("--radius", type=float, default=Camera.radius,
                   help=f"half the width of ground shown (m, default {Camera.radius:g})")
    p.add_argument("--force-scale", type=float, default=RenderConfig.force_scale,
                   help="length of the ground reaction force arrows (m/N, default "
                        f"{RenderConfig.force_scale:g})")
    p.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")
    p.add_argument("--viewer", action="store_true",
                   help="replay in Exudyn's interactive viewer instead (needs a display); "
                        "close the window or press Escape to end")
    p.add_argument("--once", action="store_true",
                   help="with --viewer: play once and close (default: loop)")


def config_from_args(args: argparse.Namespace) -> AnimationConfig:
    """An :class:`AnimationConfig` from parsed ``quadcosim animate`` options."""
    width, height = args.size
    try:
        camera = Camera(azim=args.azim, elev=args.elev, radius=args.radius,
                        follow=args.camera == "follow")
        render = RenderConfig(width=width, height=height, layout=args.layout, camera=camera,
                              force_scale=args.force_scale)
    except ValueError as exc:
        raise AnimateError(str(exc)) from None
    show = args.progress == "always" or (args.progress == "auto" and sys.stderr.isatty())
    return AnimationConfig(fps=args.fps, speed=args.speed, start=args.start, end=args.end,
                           render=render, progress=show)


def run_command(args: argparse.Namespace) -> int:
    """``quadcosim animate``: write the video (prints its path) or open the viewer."""
    config = config_from_args(args)
    if args.viewer:
        shown = replay(sample_runs(load_tracks(args.runs), config), fps=config.fps,
                       layout=config.render.layout, force_scale=config.render.force_scale,
                       loop=not args.once)
        print(f"viewer closed after {shown} frames")
        return 0
    if args.out is None:
        raise AnimateError("--out FILE is needed (a .mp4 or .gif), or --viewer")
    result = animate(args.runs, args.out, config)
    print(f"{result.path}: {result.frames} frames, {result.width}x{result.height} px, "
          f"t = {result.start:g}..{result.end:g} s at {config.speed:g}x, {config.fps:g} fps")
    return 0
