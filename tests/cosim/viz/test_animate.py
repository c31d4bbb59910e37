"""``quadcosim animate``: drawing kinematics, frame sampling, pixels, video files, CLI, viewer.

Runs are synthetic (a trot-like motion written with the master's own ``CsvRecorder``), frames are
small, so the whole file takes seconds and runs no simulation.
"""

from __future__ import annotations

import io
import itertools
import json
import logging
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import rgb_to_hsv, to_rgb
from PIL import Image, ImageSequence
from quadcosim.cosim.export.builder import ROOT
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.results.run_folder import CsvRecorder
from quadcosim.cosim.viz.animate import (
    AnimationConfig,
    animate,
    frame_progress,
    load_tracks,
    sample_runs,
)
from quadcosim.cosim.viz.mpl_frames import (
    RUN_COLORS,
    Camera,
    FrameRenderer,
    RenderConfig,
    _terrain_mesh,
)
from quadcosim.cosim.viz.progress import ProgressBar
from quadcosim.cosim.viz.scene import (
    AnimateError,
    Geometry,
    Terrain,
    Track,
    body_corners,
    frame_times,
    leg_points,
    load_track,
    rotation_matrices,
    sample,
)
from quadcosim.params.contract import (
    ATTITUDE,
    CONTACT_NAMES,
    DQ_NAMES,
    FL,
    GRF_NAMES,
    JOINT_ANGLES,
    N_Q,
    P_FOOT_NAMES,
    POSITION,
    Q_NAMES,
    YAW,
    X,
    Y,
    Z,
    joint_index,
)
from quadcosim.plant.quadruped.contact import Q_TO_TREE, foot_jacobians, geometry_vector

GEOM = Geometry.from_mech()
STAND = np.array([0.0, 0.0, 0.38, 0.0, 0.0, 0.0] + [0.0, -0.6, 1.2] * 4)
SMALL = (64, 48)


def trot_like(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q (m, 18), contact (m, 4), grf (m, 12) of a made-up trot moving forward at 0.3 m/s."""
    q = np.tile(STAND, (len(t), 1))
    q[:, X] = 0.3 * t
    q[:, Z] += 0.01 * np.sin(2 * np.pi * 2 * t)
    q[:, YAW] = 0.2 * t  # turning slowly
    swing = np.sin(2 * np.pi * 2 * t)
    diag = np.array([1.0, -1.0, -1.0, 1.0])  # FL+RR against FR+RL
    q[:, joint_index(FL, 1)::3] += 0.3 * swing[:, None] * diag  # the HFE of each leg
    contact = (swing[:, None] * diag) <= 0
    grf = np.zeros((len(t), 4, 3))
    grf[:, :, 2] = np.where(contact, 105.0, 0.0)
    return q, contact, grf.reshape(len(t), 12)


def write_run(folder: Path, t: np.ndarray, q: np.ndarray, contact=None, grf=None,
              label: str = "synthetic", columns: list[str] | None = None,
              system: str | None = None) -> Path:
    """A run folder as the master writes it: results.csv (CsvRecorder) and summary.json."""
    folder.mkdir(parents=True, exist_ok=True)
    blocks = [(Q_NAMES, q), (DQ_NAMES, np.zeros_like(q))]
    if contact is not None:
        blocks.append((CONTACT_NAMES, np.asarray(contact, dtype=float)))
    if grf is not None:
        blocks.append((GRF_NAMES, grf))
        blocks.append((P_FOOT_NAMES, leg_points(q, GEOM)[:, :, -1, :].reshape(len(t), 12)))
    names = [n for ns, _ in blocks for n in ns]
    data = np.column_stack([b for _, b in blocks])
    keep = [i for i, n in enumerate(names) if columns is None or n in columns]
    row = np.zeros(len(keep))
    rec = CsvRecorder(folder / "results.csv", [names[i] for i in keep], [(0, len(keep), row)])
    for k, tk in enumerate(t):
        row[:] = data[k, keep]
        rec.record(float(tk))
    rec.close()
    (folder / "summary.json").write_text(json.dumps({"label": label}))
    if system is not None:
        (folder / "system.toml").write_text(system)
    return folder


@pytest.fixture(scope="module")
def trot_run(tmp_path_factory) -> Path:
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.005), 6)
    q, contact, grf = trot_like(t)
    return write_run(tmp_path_factory.mktemp("runs") / "trot", t, q, contact, grf,
                     label="trot")


def body_mask(img: np.ndarray, color: str = RUN_COLORS[0]) -> np.ndarray:
    """Pixels of the body's hue (every face is the body colour times a shade)."""
    hsv = rgb_to_hsv(img / 255.0)
    hue = rgb_to_hsv(np.array(to_rgb(color)))[0]
    d = np.abs(hsv[..., 0] - hue)
    return (np.minimum(d, 1 - d) < 0.03) & (hsv[..., 1] > 0.45) & (hsv[..., 2] > 0.15)


# ------------------------------------------------------------------------------ kinematics
def test_drawing_kinematics_match_the_plant_kernel():
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.2, 1.2, (300, N_Q))
    q[:, POSITION] = rng.normal(0.0, 2.0, (300, 3))
    pts = leg_points(q, GEOM)
    geom = geometry_vector(GEOM.hip_offsets, GEOM.l_hip, GEOM.l_thigh, GEOM.l_shank)
    pos, jac = np.empty((4, 3)), np.empty((4, 3, 9))
    for k in range(len(q)):
        foot_jacobians(q[k][Q_TO_TREE], geom, pos, jac)
        np.testing.assert_allclose(pts[k, :, 3], pos, rtol=0, atol=1e-9)
    # links keep their lengths; hips sit at R (±L/2, ±W/2, 0) + x
    seg = np.linalg.norm(np.diff(pts, axis=2), axis=-1)
    np.testing.assert_allclose(seg, np.broadcast_to([GEOM.l_hip, GEOM.l_thigh, GEOM.l_shank],
                                                    seg.shape), atol=1e-12)
    hips = q[:, None, POSITION] + np.einsum("nij,lj->nli", rotation_matrices(q[:, ATTITUDE]),
                                            GEOM.hip_offsets)
    np.testing.assert_allclose(pts[:, :, 0], hips, atol=1e-12)


def test_joint_conventions_and_body_box():
    zero = np.zeros(N_Q)
    feet = leg_points(zero, GEOM)[0, :, 3]
    np.testing.assert_allclose(feet[:, 2], -GEOM.leg_length)  # all zero: straight down
    bent = zero.copy()
    bent[joint_index(FL, 0):joint_index(FL, 2) + 1] = (0.3, 0.5, 0.8)  # abduct, swing back, flex
    fl = leg_points(bent, GEOM)[0, 0]
    assert fl[3, 1] > GEOM.body_width / 2  # +HAA: foot to +y
    assert fl[3, 0] < fl[0, 0]  # +HFE (larger than KFE's effect): foot behind the hip
    assert fl[2, 0] < fl[0, 0] and fl[2, 0] < fl[3, 0] + 0.2  # knee between
    q = STAND.copy()
    q[:JOINT_ANGLES.start] = (1.0, -2.0, 0.4, 0.1, -0.2, 0.7)
    c = body_corners(q, GEOM)[0]
    np.testing.assert_allclose(c.mean(axis=0), q[POSITION], atol=1e-12)
    extent = np.linalg.norm(c[4] - c[0]), np.linalg.norm(c[2] - c[0]), np.linalg.norm(c[1] - c[0])
    np.testing.assert_allclose(extent, (GEOM.body_length, GEOM.body_width, GEOM.body_height))


def test_geometry_of_a_run_follows_its_system(tmp_path):
    t = np.array([0.0, 0.1])
    q = np.tile(STAND, (2, 1))
    system = ('[units.plant]\nfmu = "x.fmu"\nrole = "plant"\nparameters = []\n'
              '[units.plant.start]\n"body.length" = 0.7\n"shank.length" = 0.25\n')
    folder = write_run(tmp_path / "long", t, q, system=system)
    g = Geometry.for_run(folder)
    assert (g.body_length, g.l_shank, g.body_width) == (0.7, 0.25, GEOM.body_width)


def test_feet_off_the_recorded_p_foot_warn(tmp_path, caplog):
    t = np.array([0.0, 0.1])
    q, contact, grf = trot_like(t)
    folder = write_run(tmp_path / "run", t, q, contact, grf)
    other = Geometry(**{**GEOM.__dict__, "l_shank": 0.25})
    with caplog.at_level(logging.WARNING):
        load_track(read_run(folder))
    assert "p_foot" not in caplog.text
    with caplog.at_level(logging.WARNING):
        load_track(read_run(folder), geometry=other)
    assert "from the recorded p_foot" in caplog.text


# ------------------------------------------------------------------------------ sampling
@pytest.mark.parametrize(("start", "end", "fps", "speed", "n"), [
    (0.0, 1.0, 25, 1.0, 26), (0.0, 1.0, 25, 0.5, 51), (0.5, 1.45, 10, 1.0, 10),
    (0.0, 0.0, 25, 1.0, 1),
])
def test_frame_times(start, end, fps, speed, n):
    t = frame_times(start, end, fps, speed)
    assert len(t) == n and t[0] == start and t[-1] <= end + 1e-12
    np.testing.assert_allclose(np.diff(t), speed / fps)


def test_sample_interpolates_q_and_holds_contact():
    q = np.tile(STAND, (3, 1))
    q[:, X] = (0.0, 1.0, 3.0)
    contact = np.array([[1, 1, 1, 1], [0, 1, 1, 0], [1, 1, 1, 1]], dtype=bool)
    track = Track("x", np.array([0.0, 1.0, 2.0]), q, contact, None, GEOM)
    f = sample(track, np.array([0.5, 1.0, 1.5, 2.5]))
    np.testing.assert_allclose(f.q[:, X], (0.5, 1.0, 2.0, 3.0))
    assert f.contact[0].all() and not f.contact[1, 0] and not f.contact[2, 0]
    assert f.ended.tolist() == [False, False, False, True]
    np.testing.assert_allclose(f.corners.mean(axis=1), f.q[:, POSITION], atol=1e-12)


# ------------------------------------------------------------------------------ pixels
def test_body_is_drawn_where_q_says():
    """With a fixed camera, the body's colour covers the projected body and nothing else."""
    qa, qb = STAND.copy(), STAND.copy()
    qb[:JOINT_ANGLES.start] = (0.4, -0.3, 0.34, 0.1, 0.0, 0.6)
    track = Track("", np.array([0.0, 1.0]), np.stack([qa, qb]), None, None, GEOM)
    frames = sample(track, np.array([0.0, 1.0]))
    cam = Camera(follow=False, center=(0.1, -0.1), radius=0.7)
    renderer = FrameRenderer([frames], RenderConfig(width=200, height=150, camera=cam))
    tops = []
    masks = []
    for k in range(2):
        masks.append(body_mask(renderer.render(k)))
        corners = frames.corners[k]
        px = renderer.project(corners)
        top = renderer.project(corners[[1, 3, 5, 7]].mean(axis=0, keepdims=True))[0]
        tops.append(top)
        mask = masks[-1]
        assert mask.sum() > 150
        assert mask[int(top[1]), int(top[0])], "no body colour at the projected top centre"
        rows, cols = np.nonzero(mask)
        lo, hi = px.min(axis=0) - 1.5, px.max(axis=0) + 1.5
        assert (cols >= lo[0]).all() and (cols <= hi[0]).all()
        assert (rows >= lo[1]).all() and (rows <= hi[1]).all(), "body colour outside the body"
    # and each pose's body is absent where the other one is drawn
    for k in range(2):
        other = tops[1 - k]
        assert not masks[k][int(other[1]), int(other[0])]
    renderer.close()


def test_top_view_shows_body_position_and_heading():
    """Independent of the projection code: an orthographic top view of a yawed body."""
    yaw = 0.6
    q = np.tile(STAND, (3, 1))
    q[:, YAW] = yaw
    q[1, X] = 0.2  # +x
    q[2, Y] = 0.2  # +y
    track = Track("", np.arange(3.0), q, None, None, GEOM)
    frames = sample(track, np.arange(3.0))
    cam = Camera(azim=-90, elev=90, follow=False, center=(0.0, 0.0), radius=0.6,
                 projection="ortho")
    renderer = FrameRenderer([frames], RenderConfig(width=160, height=160, camera=cam))
    centroids = []
    for k in range(3):
        rows, cols = np.nonzero(body_mask(renderer.render(k)))
        x, y = cols.astype(float), -rows.astype(float)  # image up = world +y
        centroids.append((x.mean(), y.mean()))
        if k == 0:
            cov = np.cov(np.vstack([x, y]))
            w, v = np.linalg.eigh(cov)
            axis = v[:, 1]
            angle = np.arctan2(axis[1], axis[0]) % np.pi
            assert abs(angle - yaw) < 0.05
            assert w[1] / w[0] == pytest.approx((GEOM.body_length / GEOM.body_width) ** 2,
                                                rel=0.15)
    (x0, y0), (x1, y1), (x2, y2) = centroids
    scale = (x1 - x0) / 0.2  # px per m
    assert scale > 50 and abs(y1 - y0) < 1.0
    assert y2 - y0 == pytest.approx(0.2 * scale, rel=0.03) and abs(x2 - x0) < 1.0
    renderer.close()


def test_side_by_side_and_overlay(tmp_path):
    t = np.round(np.arange(0.0, 0.5, 0.01), 6)
    q, contact, grf = trot_like(t)
    first = write_run(tmp_path / "first", t, q, contact, grf, label="first")
    q[:, Y] += 0.5  # the second robot walks beside the first
    second = write_run(tmp_path / "second", t, q, contact, grf, label="second")
    for layout in ("side", "overlay"):
        config = AnimationConfig(fps=5, render=RenderConfig(width=240, height=120,
                                                            layout=layout))
        runs = sample_runs(load_tracks([first, second]), config)
        renderer = FrameRenderer(runs, config.render)
        img = renderer.render(1)
        assert img.shape == (120, 240, 3)
        below_labels = slice(30, None)
        a = body_mask(img, RUN_COLORS[0])[below_labels]
        b = body_mask(img, RUN_COLORS[1])[below_labels]
        assert a.sum() > 100 and b.sum() > 100
        cols_a, cols_b = np.nonzero(a)[1], np.nonzero(b)[1]
        if layout == "side":  # each robot in its own half, centred there by its camera
            assert cols_a.max() < 120 <= cols_b.min()
            assert abs(np.median(cols_a) - 60) < 20 and abs(np.median(cols_b) - 180) < 20
        else:  # one panel: the second robot (+y) is further from the camera
            assert abs(np.median(cols_a) - 120) < 30
            assert np.median(np.nonzero(b)[0]) < np.median(np.nonzero(a)[0])
        renderer.close()


# ------------------------------------------------------------------------------ files
def test_gif_has_the_frames(trot_run, tmp_path):
    out = tmp_path / "a.gif"
    config = AnimationConfig(fps=10, render=RenderConfig(width=SMALL[0], height=SMALL[1]))
    done: list[int] = []
    result = animate([trot_run], out, config, progress=done.append)
    assert result.frames == 11 and (result.start, result.end) == (0.0, 1.0)
    assert done == list(range(1, 12))
    with Image.open(out) as im:
        assert im.size == SMALL and im.n_frames == 11 and im.info["duration"] == 100
        frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
    assert all(not np.array_equal(a, b) for a, b in itertools.pairwise(frames))
    assert not list(tmp_path.glob(".*partial*"))


def test_mp4_has_the_frames(trot_run, tmp_path):
    import av  # PyAV (FFmpeg's libraries) only for this test

    out = tmp_path / "a.mp4"
    config = AnimationConfig(fps=10, speed=0.5, end=0.5,
                             render=RenderConfig(width=SMALL[0], height=SMALL[1]))
    result = animate([trot_run], out, config)
    assert result.frames == 11
    with av.open(str(out)) as c:
        stream = c.streams.video[0]
        assert (stream.codec_context.width, stream.codec_context.height) == SMALL
        assert float(stream.average_rate) == pytest.approx(10.0)
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == 11 and frames[0].shape == (SMALL[1], SMALL[0], 3)
    diffs = [np.abs(a.astype(int) - b).mean() for a, b in itertools.pairwise(frames)]
    assert min(diffs) > 0.1


def test_bad_input_is_named(trot_run, tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_tracks([tmp_path / "nope"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no results\.csv"):
        load_tracks([tmp_path / "empty"])
    t = np.array([0.0, 0.1])
    partial = write_run(tmp_path / "partial", t, np.tile(STAND, (2, 1)),
                        columns=Q_NAMES[:10])
    with pytest.raises(AnimateError, match=r"partial/results.csv: missing column\(s\) q\[11\]"):
        load_tracks([partial])
    with pytest.raises(AnimateError, match=r"unsupported output extension '\.avi'"):
        animate([trot_run], tmp_path / "a.avi")
    with pytest.raises(AnimateError, match="even width and height"):
        animate([trot_run], tmp_path / "a.mp4",
                AnimationConfig(render=RenderConfig(width=65, height=48)))
    with pytest.raises(AnimateError, match="outside the recorded times"):
        animate([trot_run], tmp_path / "a.gif", AnimationConfig(start=5.0))
    with pytest.raises(ValueError, match="layout"):
        RenderConfig(layout="grid")
    assert not list(tmp_path.glob("*.gif")) and not list(tmp_path.glob("*.mp4"))


def test_progress_bar():
    buf = io.StringIO()
    bar = ProgressBar(stream=buf)
    progress = frame_progress(bar, 4)
    for k in range(1, 5):
        progress(k)
    bar.done()
    text = buf.getvalue()
    assert text.startswith("\r[") and "100.0% frame 4/4  " in text and " frames/s " in text
    assert text.endswith("\n")


# ------------------------------------------------------------------------------ CLI, viewer
def quadcosim(*args, env=None, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def test_cli(trot_run, tmp_path):
    p = quadcosim("animate", "--help")
    assert p.returncode == 0 and "usage: quadcosim animate" in p.stdout and "--viewer" in p.stdout
    out = tmp_path / "cli.gif"
    p = quadcosim("animate", trot_run, "--out", out, "--size", "64x48", "--fps", "5",
                  "--speed", "2", "--layout", "overlay", "--camera", "fixed")
    assert p.returncode == 0, p.stderr
    assert f"{out}: 3 frames, 64x48 px, t = 0..0.8 s at 2x, 5 fps" in p.stdout
    assert "\r[" not in p.stderr  # no progress bar without a terminal
    p = quadcosim("animate", trot_run, "--out", tmp_path / "x.webm")
    assert p.returncode == 1 and "unsupported output extension '.webm'" in p.stderr
    p = quadcosim("animate", trot_run, "--size", "64by48", "--out", out)
    assert p.returncode == 2 and "expected WIDTHxHEIGHT" in p.stderr
    p = quadcosim("animate", trot_run)
    assert p.returncode == 1 and "--out FILE is needed" in p.stderr
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    p = subprocess.run([sys.executable, "-m", "quadcosim", "animate", str(trot_run), "--viewer"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 1 and "no display: DISPLAY is not set" in p.stderr


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb (Debian package xvfb)")
def test_viewer_replays_on_a_display(trot_run, tmp_path):
    display = f":{90 + os.getpid() % 100}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "800x600x24"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(50):
            if Path(f"/tmp/.X11-unix/X{display[1:]}").exists():
                break
            time.sleep(0.1)
        p = quadcosim("animate", trot_run, "--viewer", "--once", "--end", "0.2", "--fps", "25",
                      env={"DISPLAY": display}, timeout=120)
        assert p.returncode == 0, p.stderr
        assert "viewer closed after 6 frames" in p.stdout
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)


STEP_SYSTEM = ('[units.plant]\nfmu = "x.fmu"\nrole = "plant"\nparameters = []\n'
               '[units.plant.start]\n"ground.terrain" = "steps"\n"ground.step_count" = 1\n'
               '"ground.step_edges[1]" = 0.25\n"ground.step_heights[1]" = 0.1\n')


def test_terrain_of_a_run_follows_its_system_and_is_drawn(tmp_path):
    t = np.array([0.0, 0.1])
    q = np.tile(STAND, (2, 1))
    q[:, 2] += 0.01  # feet 1 cm up
    flat = write_run(tmp_path / "flat", t, q)
    step = write_run(tmp_path / "step", t, q, system=STEP_SYSTEM)
    assert Terrain.for_run(flat).flat
    terrain = Terrain.for_run(step)
    np.testing.assert_allclose(terrain.heights(np.array([0.0, 0.2, 0.25, 0.5]), np.zeros(4)),
                               [0.0, 0.0, 0.05, 0.1], atol=1e-12)
    # without recorded contacts: the front feet (x = +0.25) are inside the riser, the rear not
    frames = sample(load_track(read_run(step)), t)
    assert frames.contact[0].tolist() == [True, True, False, False]
    # the drawn ground: a mesh at the step's heights, its riser (around x = 0.25) the darkest
    quads, colors = _terrain_mesh(terrain, 0.3, 0.0, 0.5)
    assert quads[..., 2].min() == 0.0 and quads[..., 2].max() == pytest.approx(0.1)
    brightness = colors[:, :3].sum(axis=1)
    darkest = quads[brightness == brightness.min()][..., 0].mean(axis=1)
    assert np.all(np.abs(darkest - 0.25) < 0.05)
    cam = Camera(follow=False, center=(0.3, 0.0), radius=0.5)
    renderer = FrameRenderer([frames], RenderConfig(width=200, height=150, camera=cam))
    img = renderer.render(0)
    renderer.close()
    assert img.shape == (150, 200, 3)
