"""wbc.viz: frames of a recorded rollout, cameras, the MP4 writer, the frame grid.

The rendered frames are compared with :meth:`Plant.render` of the same state (a second
renderer), a :class:`Camera` with the model's named camera of the same pose, the video with
ffmpeg's own decoding (the binary imageio-ffmpeg ships), the grid with the PNG read back.
"""

from __future__ import annotations

import os
import pickle
import re
import stat
import subprocess

import imageio_ffmpeg  # the experiments extra (requirements.lock)
import numpy as np
import pytest

from wbc.control import Controller, Rollout, simulate
from wbc.errors import (
    InvalidInputError,
    MediaError,
    NonFiniteError,
    ShapeError,
    UnknownNameError,
)
from wbc.robots import get_robot
from wbc.tasks import Attractor, DefaultPrior
from wbc.viz import Camera, frame_times, frames_grid, render_rollout, save_video

DT = 0.01
#: Small images keep the software renderer fast (about 0.1 s a frame).
W, H = 128, 96
#: The contact markers need a few more pixels.
WC, HC = 320, 240
#: Mean absolute error of a decoded H.264 frame (crf 18) [0..255] (observed 0.3 to 0.8).
DECODE_TOL = 2.0


@pytest.fixture(scope="module")
def planar3():
    return get_robot("planar", n_links=3)


@pytest.fixture(scope="module")
def run(planar3):
    """A planar 3-link arm reaching for 1 s (100 ticks), and its plant left at the end."""
    reach = Attractor("reach", "ee", [1.0, 1.5], kp=50.0, cov=1e-3, axes=(0, 1))
    ctrl = Controller(planar3.model, DefaultPrior(kd=2.0), [reach], "bayesian", dt=DT)
    plant = planar3.plant(dt=DT)
    roll = simulate(plant, ctrl, 1.0, record=())
    assert np.abs(roll.q[-1] - roll.q[0]).max() > 0.5  # it moved
    return plant, roll


def _hand_rollout(plant, q, floating=False) -> Rollout:
    q = np.asarray(q, dtype=float)
    n, nv = len(q), plant.nv
    return Rollout(
        times=DT * np.arange(n),
        q=q,
        qd=np.zeros((n, nv)),
        qdd=np.zeros((n, nv)),
        tau=np.zeros((n, plant.na)),
        joint_names=plant.joint_names,
        dt=DT,
        floating=floating,
    )


# ------------------------------------------------------------------------------ rendering


def test_frames_are_the_recorded_states(run):
    plant, roll = run
    before = (plant.q, plant.qd, plant.qdd, plant.time)
    times = [0.0, 0.3, 0.99]
    frames = render_rollout(plant, roll, times, camera="front", width=W, height=H)
    assert frames.shape == (3, H, W, 3) and frames.dtype == np.uint8
    # The plant's own state is untouched.
    for a, b in zip(before, (plant.q, plant.qd, plant.qdd, plant.time)):
        np.testing.assert_array_equal(a, b)
    # Each frame is what the plant's own renderer shows in the recorded state.
    for frame, t in zip(frames, times):
        k = int(round(t / DT))
        plant.reset(roll.q[k], roll.qd[k])
        np.testing.assert_array_equal(frame, plant.render("front", W, H))
    # Different states look different; the arm moved by > 0.5 rad.
    assert np.abs(frames[0].astype(int) - frames[2]).mean() > 1.0
    # The nearest tick is taken: 0.004 s is tick 0, 0.006 s tick 1.
    near = render_rollout(plant, roll, [0.004, 0.006, 0.0, 0.01], camera="front", width=W, height=H)
    np.testing.assert_array_equal(near[:2], near[2:])
    assert (near[0] != near[1]).any()


def test_frame_times_and_default_frames(run):
    plant, roll = run  # ticks at 0, 0.01, ..., 0.99 s
    np.testing.assert_allclose(frame_times(roll, 5.0), [0.0, 0.2, 0.4, 0.6, 0.8])
    assert frame_times(roll, 30.0).shape == (int(0.99 * 30) + 1,)
    frames = render_rollout(plant, roll, fps=2.5, width=W, height=H)  # 0, 0.4, 0.8 s
    by_time = render_rollout(plant, roll, [0.0, 0.4, 0.8], width=W, height=H)
    np.testing.assert_array_equal(frames, by_time)


def test_camera_matches_the_named_camera(planar3):
    plant = planar3.plant(dt=DT)
    m = plant.model
    roll = _hand_rollout(plant, [planar3.q_home, planar3.q_home + 0.5])
    named = render_rollout(plant, roll, [0.0, DT], camera="front", width=W, height=H)
    # "front" sits at (cx, cy, d) looking down -z with image x = world x: the free camera
    # looking straight down (elevation -90) along heading +y (azimuth 90) from d.
    cx, cy, d = m.cam_pos[0]
    assert float(m.cam_fovy[0]) == float(m.vis.global_.fovy)
    free = Camera((cx, cy, 0.0), d, azimuth=90.0, elevation=-90.0)
    np.testing.assert_array_equal(
        render_rollout(plant, roll, [0.0, DT], camera=free, width=W, height=H), named
    )
    # Heading +x instead (azimuth 0): the image's up is world x, its right world -y,
    # the same picture turned a quarter counter-clockwise (a square image).
    up_x = Camera((cx, cy, 0.0), d, azimuth=0.0, elevation=-90.0)
    sq = render_rollout(plant, roll, [DT], camera="front", width=H, height=H)[0]
    turned = render_rollout(plant, roll, [DT], camera=up_x, width=H, height=H)[0]
    assert np.abs(turned.astype(int) - np.rot90(sq, 1)).mean() < 1.0
    assert np.abs(turned.astype(int) - np.rot90(sq, -1)).mean() > 3.0
    # Camera.default is MuJoCo's own free camera (index -1).
    np.testing.assert_array_equal(
        render_rollout(plant, roll, [DT], camera=Camera.default(plant), width=W, height=H),
        render_rollout(plant, roll, [DT], camera=-1, width=W, height=H),
    )
    cam = Camera.default(m, azimuth=180.0)
    assert cam.azimuth == 180.0 and cam.distance == pytest.approx(1.5 * m.stat.extent)


def test_floating_base_and_contacts():
    robot = get_robot("icub_standing")
    plant = robot.plant()
    up = robot.q_home.copy()
    up[2] += 0.1  # off the floor: no contact
    down = robot.q_home.copy()
    down[2] -= 0.002  # feet 2 mm into the floor
    moved = robot.q_home.copy()
    moved[0] += 0.3  # the base 0.3 m along x
    roll = _hand_rollout(plant, [up, down, moved], floating=True)
    frames = render_rollout(plant, roll, [0.0, DT, 2 * DT], camera="side", width=WC, height=HC)
    for k in range(3):
        plant.reset(roll.q[k])
        np.testing.assert_array_equal(frames[k], plant.render("side", WC, HC))
    assert np.abs(frames[2].astype(int) - frames[1]).mean() > 1.0
    # Contact points are drawn where MuJoCo finds contacts, and only there.
    plant.reset(up)
    assert not plant.contacts()
    plant.reset(down)
    assert plant.contacts()
    marked = render_rollout(
        plant, roll, [0.0, DT], camera="side", width=WC, height=HC, contacts=True
    )
    np.testing.assert_array_equal(marked[0], frames[0])
    assert (marked[1] != frames[1]).any(axis=-1).sum() > 10


def test_render_bad_input(run, planar3):
    plant, roll = run
    with pytest.raises(InvalidInputError, match="outside"):
        render_rollout(plant, roll, [1.5], width=W, height=H)
    with pytest.raises(InvalidInputError, match="outside"):
        render_rollout(plant, roll, [-0.1], width=W, height=H)
    with pytest.raises(NonFiniteError):
        render_rollout(plant, roll, [np.nan], width=W, height=H)
    with pytest.raises(ShapeError):
        render_rollout(plant, roll, [], width=W, height=H)
    with pytest.raises(UnknownNameError):
        render_rollout(plant, roll, [0.0], camera="nowhere", width=W, height=H)
    with pytest.raises(InvalidInputError, match="camera"):
        render_rollout(plant, roll, [0.0], camera=3, width=W, height=H)
    with pytest.raises(InvalidInputError, match="camera"):
        render_rollout(plant, roll, [0.0], camera=1.0, width=W, height=H)
    with pytest.raises(InvalidInputError, match="offscreen"):
        render_rollout(plant, roll, [0.0], width=4000, height=H)
    with pytest.raises(InvalidInputError, match="width"):
        render_rollout(plant, roll, [0.0], width=0, height=H)
    for fps in (0.0, -1.0, np.inf, True, "30"):
        with pytest.raises(InvalidInputError, match="fps"):
            render_rollout(plant, roll, fps=fps, width=W, height=H)
    with pytest.raises(InvalidInputError, match="contacts"):
        render_rollout(plant, roll, [0.0], contacts=1)
    with pytest.raises(InvalidInputError, match="rollout"):
        render_rollout(plant, roll.q, [0.0])
    with pytest.raises(InvalidInputError, match="plant"):
        render_rollout(planar3, roll, [0.0])
    other = get_robot("planar", n_links=4).plant(dt=DT)
    with pytest.raises(InvalidInputError, match="joints"):
        render_rollout(other, roll, [0.0])
    n = roll.times.shape[0]
    floating = Rollout(
        times=roll.times,
        q=np.zeros((n, 10)),
        qd=np.zeros((n, 9)),
        qdd=np.zeros((n, 9)),
        tau=np.zeros((n, 3)),
        joint_names=roll.joint_names,
        dt=DT,
        floating=True,
    )
    with pytest.raises(InvalidInputError, match="floating"):
        render_rollout(plant, floating, [0.0])


def test_camera_bad_input(planar3):
    with pytest.raises(ShapeError):
        Camera((0.0, 0.0), 1.0)
    with pytest.raises(NonFiniteError):
        Camera((0.0, 0.0, np.nan), 1.0)
    for d in (0.0, -1.0, "1"):
        with pytest.raises(InvalidInputError, match="distance"):
            Camera((0.0, 0.0, 0.0), d)
    with pytest.raises(InvalidInputError, match="elevation"):
        Camera((0.0, 0.0, 0.0), 1.0, elevation=-91.0)
    with pytest.raises(InvalidInputError, match="azimuth"):
        Camera((0.0, 0.0, 0.0), 1.0, azimuth=np.inf)
    with pytest.raises(UnknownNameError):
        Camera.default(planar3.plant(), zoom=2.0)
    with pytest.raises(InvalidInputError, match="model"):
        Camera.default(planar3)


# ------------------------------------------------------------------------------ video


def _pattern(n: int, h: int = 64, w: int = 96) -> np.ndarray:
    """Frame k: a red left third, a green middle, a blue right third, and a white 16 x 32
    block 4 k rows down (so the frames are told apart and the channel order checked). The
    edges lie on even pixels: 4:2:0 colour is stored per 2 x 2 block."""
    f = np.zeros((n, h, w, 3), dtype=np.uint8)
    f[:, :, : w // 3, 0] = 220
    f[:, :, w // 3 : 2 * w // 3, 1] = 220
    f[:, :, 2 * w // 3 :, 2] = 220
    for k in range(n):
        r = 4 + 4 * k
        f[k, r : r + 16, w // 2 - 16 : w // 2 + 16] = 255
    return f


def _decode(path):
    """ffmpeg's own decoding of ``path`` (the binary imageio-ffmpeg ships): the stream's
    codec, pixel format, size and frame rate from its log, the frames as RGB."""
    out = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", "-i", str(path)]
        + ["-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        check=True,
    )
    log = out.stderr.decode()
    stream = re.search(r"Video: (\w+) .*?, (\w+)\(.*?, (\d+)x(\d+).*?, ([\d.]+) fps", log)
    assert stream, log
    codec, pix_fmt, w, h, fps = stream.groups()
    meta = {"codec": codec, "pix_fmt": pix_fmt, "size": (int(w), int(h)), "fps": float(fps)}
    raw = np.frombuffer(out.stdout, np.uint8)
    assert raw.size % (int(w) * int(h) * 3) == 0
    return meta, raw.reshape(-1, int(h), int(w), 3)


def test_video_round_trip(tmp_path):
    frames = _pattern(10)
    path = save_video(frames, tmp_path / "sub" / "run.mp4", fps=12.5)
    assert path == tmp_path / "sub" / "run.mp4"
    assert os.listdir(path.parent) == ["run.mp4"]  # no temporary file left
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask  # as open() would make it
    meta, decoded = _decode(path)
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["size"] == (96, 64) and meta["fps"] == pytest.approx(12.5)
    assert decoded.shape == frames.shape
    assert imageio_ffmpeg.count_frames_and_secs(str(path)) == (10, pytest.approx(0.8))
    # Decoded frame i against original j: near on the diagonal only (in order, none lost).
    err = np.abs(decoded.astype(float)[:, None] - frames[None]).mean(axis=(2, 3, 4))
    assert err.diagonal().max() < DECODE_TOL
    assert (err + np.diag(np.full(10, np.inf))).min() > 4 * DECODE_TOL  # observed 8
    # The colours survive (RGB, not BGR): the left third red, the right third blue.
    left, right = decoded[:, 40:, 5].astype(int), decoded[:, 40:, -5].astype(int)
    assert (left[..., 0] > 180).all() and (left[..., 2] < 40).all()
    assert (right[..., 2] > 180).all() and (right[..., 0] < 40).all()


def test_video_of_a_rollout(run, tmp_path):
    plant, roll = run
    frames = render_rollout(plant, roll, fps=5.0, width=W, height=H)
    path = save_video(list(frames), tmp_path / "reach.mp4", fps=5.0)
    meta, decoded = _decode(path)
    assert decoded.shape == (5, H, W, 3) and meta["fps"] == pytest.approx(5.0)
    assert np.abs(decoded.astype(float) - frames).mean(axis=(1, 2, 3)).max() < DECODE_TOL
    # A frame rate of 1/0.03 s is stored as 100/3.
    meta, _ = _decode(save_video(frames[:2], tmp_path / "third.mp4", fps=1 / 0.03))
    assert meta["fps"] == pytest.approx(100 / 3, rel=1e-3)


def test_video_bad_input(tmp_path):
    good = _pattern(2)
    out = tmp_path / "v.mp4"
    with pytest.raises(InvalidInputError, match="uint8"):
        save_video(good.astype(float), out)
    with pytest.raises(InvalidInputError, match="uint8"):
        save_video(good.astype(np.uint16), out)
    with pytest.raises(ShapeError):
        save_video(good[..., :2], out)
    with pytest.raises(ShapeError):
        save_video(good[0], out)  # one image, not a sequence of frames
    with pytest.raises(ShapeError):
        save_video([], out)
    with pytest.raises(ShapeError, match=r"frames\[1\]"):
        save_video([good[0], good[1, :32]], out)
    with pytest.raises(ShapeError, match="even"):
        save_video(good[:, :63], out)
    with pytest.raises(ShapeError, match="even"):
        save_video(good[:, :, :95], out)
    with pytest.raises(InvalidInputError, match="frames"):
        save_video("frames", out)
    for fps in (0.0, -5.0, np.nan, np.inf, False, "30", 1e-6):
        with pytest.raises(InvalidInputError, match="fps"):
            save_video(good, out, fps=fps)
    for crf in (-1, 52, 18.0):
        with pytest.raises(InvalidInputError, match="crf"):
            save_video(good, out, crf=crf)
    with pytest.raises(InvalidInputError, match="path"):
        save_video(good, tmp_path / "v.avi")
    with pytest.raises(InvalidInputError, match="path"):
        save_video(good, 3)
    (tmp_path / "dir.mp4").mkdir()
    with pytest.raises(InvalidInputError, match="folder"):
        save_video(good, tmp_path / "dir.mp4")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InvalidInputError, match="path"):
        save_video(good, tmp_path / "file" / "v.mp4")  # its folder would be a file
    assert not out.exists()


def test_video_encoder_failure_leaves_the_old_file(tmp_path, monkeypatch):
    import wbc.viz as viz

    path = save_video(_pattern(3), tmp_path / "v.mp4")
    old = path.read_bytes()
    monkeypatch.setattr(viz, "_ffmpeg", lambda: "false")  # exits 1 at once
    with pytest.raises(MediaError, match="exit 1") as info:
        save_video(_pattern(5), path)
    assert str(pickle.loads(pickle.dumps(info.value))) == str(info.value)  # crosses workers
    assert path.read_bytes() == old
    assert os.listdir(tmp_path) == ["v.mp4"]


# ------------------------------------------------------------------------------ grid


def test_frames_grid(tmp_path):
    import matplotlib.image as mpimg

    red = np.zeros((3, 40, 60, 3), dtype=np.uint8)
    red[..., 0] = 255
    blue = np.zeros((3, 40, 60, 3), dtype=np.uint8)
    blue[..., 2] = 255
    path = frames_grid(
        {"qp": red, "bayesian": list(blue)},
        tmp_path / "f" / "grid.png",
        titles=["t = 0 s", "t = 1 s", "t = 2 s"],
        suptitle="reaching",
        cell_width=2.0,
        dpi=50,
    )
    assert os.listdir(path.parent) == ["grid.png"]
    img = mpimg.imread(path)
    # figsize (3 * 2.0 + 0.4, 2 * 2.0 * 40 / 60 + 0.3) inch at 50 dpi
    assert img.shape[:2] == (round(50 * (2 * 2.0 * 40 / 60 + 0.3)), round(50 * 6.4))
    rgb = img[..., :3]
    is_red = (rgb[..., 0] > 0.9) & (rgb[..., 1] < 0.1) & (rgb[..., 2] < 0.1)
    is_blue = (rgb[..., 2] > 0.9) & (rgb[..., 0] < 0.1) & (rgb[..., 1] < 0.1)
    rows_red = np.nonzero(is_red.any(axis=1))[0]
    rows_blue = np.nonzero(is_blue.any(axis=1))[0]
    assert rows_red.max() < rows_blue.min()  # the first row on top
    cell = (2.0 * 50) * (40 * 50 * 2.0 / 60)  # one frame's area [pixel]
    assert 2.0 * cell < is_red.sum() <= 3.0 * cell  # three frames, somewhat shrunk
    assert 2.0 * cell < is_blue.sum() <= 3.0 * cell


def test_frames_grid_bad_input(tmp_path):
    f = np.zeros((2, 8, 8, 3), dtype=np.uint8)
    out = tmp_path / "g.png"
    with pytest.raises(InvalidInputError, match="rows"):
        frames_grid({}, out)
    with pytest.raises(InvalidInputError, match="rows"):
        frames_grid([f], out)
    with pytest.raises(InvalidInputError, match="labels"):
        frames_grid({1: f}, out)
    with pytest.raises(ShapeError, match="'b'"):
        frames_grid({"a": f, "b": f[:1]}, out)
    with pytest.raises(InvalidInputError, match="uint8"):
        frames_grid({"a": f.astype(float)}, out)
    with pytest.raises(ShapeError, match="titles"):
        frames_grid({"a": f}, out, titles=["one"])
    with pytest.raises(InvalidInputError, match="titles"):
        frames_grid({"a": f}, out, titles="ab")
    with pytest.raises(InvalidInputError, match="cell_width"):
        frames_grid({"a": f}, out, cell_width=0.0)
    with pytest.raises(InvalidInputError, match="dpi"):
        frames_grid({"a": f}, out, dpi=5)
    with pytest.raises(InvalidInputError, match="path"):
        frames_grid({"a": f}, tmp_path / "g.jpg")
    (tmp_path / "file").write_text("x")
    with pytest.raises(InvalidInputError, match="path"):
        frames_grid({"a": f}, tmp_path / "file" / "g.png")
    assert not out.exists()
