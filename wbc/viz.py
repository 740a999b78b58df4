"""Pictures of runs: frames of a recorded rollout, MP4 videos, grids of frames.

::

    from wbc.control import simulate
    from wbc.viz import Camera, frames_grid, render_rollout, save_video

    roll = simulate(plant, controller, 3.0)
    frames = render_rollout(plant, roll, fps=30)              # (90, 480, 640, 3) uint8
    save_video(frames, "results/run.mp4", fps=30)             # H.264, plays in real time
    cam = Camera(lookat=(0.4, 0.0, 0.3), distance=1.8, azimuth=135.0, elevation=-20.0)
    times = (0.5, 1.0, 2.0)
    frames_grid(
        {name: render_rollout(plant, r, times, camera=cam) for name, r in rolls.items()},
        "results/frames.png",
        titles=[f"t = {t:.1f} s" for t in times],
    )

Nothing is simulated again: :func:`render_rollout` puts each recorded state ``(q, qd)``
into the plant (:meth:`wbc.robots.Plant.reset`, so a floating base works the same) and
renders it with MuJoCo's offscreen renderer; the plant's own state is restored afterwards.

Reference
---------
``render_rollout(plant, rollout, times=None, *, fps=30.0, camera=None, width=640,
height=480, contacts=False) -> (n, height, width, 3) uint8``
    ``times`` (n,) [s]: the recorded tick nearest each time (they must lie within the
    rollout); ``None``: :func:`frame_times` ``(rollout, fps)``, one frame every ``1 / fps``
    seconds of simulated time. ``camera``: a :class:`Camera`, a camera name or index of the
    model, or ``None`` (the model's first camera, else MuJoCo's free camera).
    ``contacts``: mark MuJoCo's contact points.
``frame_times(rollout, fps=30.0) -> (n,) [s]``
    ``t_0 + k / fps`` for every such time within the rollout.
``Camera(lookat, distance, azimuth=90.0, elevation=-20.0)``
    A free camera: looks at ``lookat`` (3,) [m] from ``distance`` [m]; ``azimuth`` [deg]
    is the heading of the view direction (from world x towards y), ``elevation`` [deg] its
    angle above the horizontal (negative: looking down). ``Camera.default(model)``:
    MuJoCo's free camera for the model (its centre and extent), with overrides.
``save_video(frames, path, fps=30.0, *, crf=18) -> Path``
    An H.264 MP4 (yuv420p, playable by browsers and players) of the (n, H, W, 3) uint8
    frames, H and W even; written atomically (a temporary file beside ``path``, then
    renamed). Encoded by the ffmpeg that the ``imageio-ffmpeg`` wheel ships (the
    ``experiments`` extra); no system ffmpeg is needed.
``frames_grid(rows, path, *, titles=None, suptitle=None, cell_width=3.2, dpi=100) -> Path``
    A PNG figure: one row per entry of ``rows`` (label → frames, e.g. one per method), one
    column per frame (e.g. the same times), the label at the left of each row and
    ``titles`` above the columns; written atomically. Needs matplotlib (the
    ``experiments`` extra).

Errors: bad frames (not uint8, not (H, W, 3), sizes that differ), a bad ``fps``, times
outside the rollout, a rollout of other joints than the plant's, an unknown camera raise
:class:`~wbc.errors.InvalidInputError` (``ShapeError``, ``UnknownNameError``) naming the
parameter; a path that cannot be written raises ``InvalidInputError("path", ...)``; an
encoder failure :class:`~wbc.errors.MediaError` with ffmpeg's message.

Rendering needs an OpenGL backend: ``MUJOCO_GL=egl`` (the default :mod:`wbc` sets) works
without a display. With Mesa's software renderer a frame takes about 0.1 s.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (headless rendering)

import copy
import math
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import mujoco
import numpy as np

from wbc._io import _umask, atomic_open
from wbc._validation import as_array, as_number, as_positive
from wbc.control._rollout import Rollout
from wbc.errors import InvalidInputError, MediaError, ShapeError, UnknownNameError
from wbc.robots._args import as_int
from wbc.robots._plant import Plant

__all__ = [
    "DEFAULT_FPS",
    "Camera",
    "frame_times",
    "frames_grid",
    "render_rollout",
    "save_video",
]

#: Frames per second [1/s] of :func:`render_rollout` and :func:`save_video` by default.
DEFAULT_FPS = 30.0
#: The frame rate is stored in the MP4 as a fraction with at most this denominator.
FPS_DENOMINATOR = 1001
#: x264's constant rate factor by default: 0 lossless, 51 worst; 18 is visually lossless.
DEFAULT_CRF = 18


# ------------------------------------------------------------------------------ cameras
@dataclass(frozen=True)
class Camera:
    """A free camera (MuJoCo's ``mjvCamera`` of type free) looking at a point.

    The camera sits at ``lookat - distance * f`` and looks along
    ``f = (cos e cos a, cos e sin a, sin e)`` (``a`` the azimuth, ``e`` the elevation), with
    world z up in the image (at ``elevation = -90`` the image's up is the direction of the
    azimuth).

    Parameters
    ----------
    lookat
        The point at the centre of the image (3,) [m], world coordinates.
    distance
        From ``lookat`` to the camera [m], > 0.
    azimuth
        Heading of the view direction [deg], from world x towards world y: 90 looks along
        +y (the camera on the -y side), 180 along -x.
    elevation
        Angle of the view direction above the horizontal [deg], in [-90, 90]: negative
        looks down, -90 straight down.
    """

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float = 90.0
    elevation: float = -20.0

    def __post_init__(self) -> None:
        lookat = as_array("lookat", self.lookat, ndim=1)
        if lookat.shape != (3,):
            raise ShapeError("lookat", f"expected shape (3,) [m], got {lookat.shape}")
        object.__setattr__(self, "lookat", tuple(float(v) for v in lookat))
        object.__setattr__(self, "distance", as_positive("distance", self.distance))
        azimuth = as_number("azimuth", self.azimuth)
        if not math.isfinite(azimuth):
            raise InvalidInputError("azimuth", f"expected a finite angle [deg], got {azimuth}")
        object.__setattr__(self, "azimuth", azimuth)
        elevation = as_number("elevation", self.elevation)
        if not -90.0 <= elevation <= 90.0:
            raise InvalidInputError(
                "elevation", f"expected an angle in [-90, 90] [deg], got {elevation}"
            )
        object.__setattr__(self, "elevation", elevation)

    @classmethod
    def default(cls, model: mujoco.MjModel | Plant, **overrides) -> Camera:
        """MuJoCo's free camera of ``model`` (a ``mujoco.MjModel`` or a plant): looking at
        the model's centre (``stat.center``) from 1.5 times its extent, at the model's
        ``visual/global`` azimuth and elevation; ``overrides`` replace any of the four
        fields (e.g. ``azimuth=180.0``)."""
        if isinstance(model, Plant):
            model = model.model
        if not isinstance(model, mujoco.MjModel):
            raise InvalidInputError(
                "model", f"expected a mujoco.MjModel or a Plant, got {type(model).__name__}"
            )
        unknown = sorted(set(overrides) - {"lookat", "distance", "azimuth", "elevation"})
        if unknown:
            raise UnknownNameError(
                "overrides", unknown[0], ["azimuth", "distance", "elevation", "lookat"]
            )
        fields = {
            "lookat": tuple(float(v) for v in model.stat.center),
            "distance": 1.5 * float(model.stat.extent),
            "azimuth": float(model.vis.global_.azimuth),
            "elevation": float(model.vis.global_.elevation),
        }
        fields.update(overrides)
        return cls(**fields)

    def mjv_camera(self) -> mujoco.MjvCamera:
        """This camera as a ``mujoco.MjvCamera`` (type free)."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat
        cam.distance = self.distance
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation
        return cam


def _model_camera(model: mujoco.MjModel, camera) -> int | mujoco.MjvCamera:
    """The camera argument of ``mujoco.Renderer.update_scene`` (as :meth:`Plant.render`)."""
    if camera is None:
        return 0 if model.ncam > 0 else -1
    if isinstance(camera, Camera):
        return camera.mjv_camera()
    if isinstance(camera, str):
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam < 0:
            obj = mujoco.mjtObj.mjOBJ_CAMERA
            known = [n for i in range(model.ncam) if (n := mujoco.mj_id2name(model, obj, i))]
            raise UnknownNameError("camera", camera, known)
        return cam
    try:
        cam = as_int("camera", camera)
    except InvalidInputError:
        raise InvalidInputError(
            "camera",
            f"expected a wbc.viz.Camera, a camera name or index, or None; got {camera!r}",
        ) from None
    if not -1 <= cam < model.ncam:
        raise InvalidInputError(
            "camera", f"camera index {cam} out of range [-1, {model.ncam}) (-1: free camera)"
        )
    return cam


# ------------------------------------------------------------------------------ rendering
def _check_fps(fps) -> float:
    fps = as_positive("fps", fps)
    if Fraction(fps).limit_denominator(FPS_DENOMINATOR) <= 0:
        raise InvalidInputError("fps", f"expected at least 1/{FPS_DENOMINATOR} [1/s], got {fps}")
    return fps


def _check_rollout(rollout) -> Rollout:
    if not isinstance(rollout, Rollout):
        raise InvalidInputError(
            "rollout", f"expected a wbc.control.Rollout, got {type(rollout).__name__}"
        )
    if rollout.times.shape[0] == 0:
        raise InvalidInputError("rollout", "the rollout has no ticks")
    return rollout


def frame_times(rollout: Rollout, fps: float = DEFAULT_FPS) -> np.ndarray:
    """The times (n,) [s] of a video of ``rollout`` at ``fps`` [1/s]: ``t_0 + k / fps`` for
    ``k = 0, 1, ...`` while within the recorded times (``t_0`` the first tick's)."""
    rollout = _check_rollout(rollout)
    fps = _check_fps(fps)
    t0, t1 = float(rollout.times[0]), float(rollout.times[-1])
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps


def _ticks(rollout: Rollout, times) -> np.ndarray:
    """The index of the recorded tick nearest each time; times outside the recording (by
    more than half a step) are refused, not moved onto its ends."""
    t = as_array("times", times)
    if t.ndim == 0:
        t = t.reshape(1)
    if t.ndim != 1 or t.shape[0] == 0:
        raise ShapeError("times", f"expected a non-empty (n,) array [s], got shape {t.shape}")
    rec = rollout.times
    half = 0.5 * rollout.dt if rollout.dt > 0 else 0.0
    lo, hi = float(rec[0]) - half, float(rec[-1]) + half
    outside = (t < lo - 1e-12) | (t > hi + 1e-12)
    if outside.any():
        bad = float(t[np.argmax(outside)])
        raise InvalidInputError(
            "times",
            f"t = {bad:.6g} s is outside the rollout's recorded "
            f"[{float(rec[0]):.6g}, {float(rec[-1]):.6g}] s",
        )
    if rec.shape[0] == 1:
        return np.zeros(t.shape[0], dtype=int)
    k = np.clip(np.searchsorted(rec, t), 1, rec.shape[0] - 1)
    nearer_left = (t - rec[k - 1]) <= (rec[k] - t)
    return np.where(nearer_left, k - 1, k)


def render_rollout(
    plant: Plant,
    rollout: Rollout,
    times=None,
    *,
    fps: float = DEFAULT_FPS,
    camera: Camera | str | int | None = None,
    width: int = 640,
    height: int = 480,
    contacts: bool = False,
) -> np.ndarray:
    """Frames (n, height, width, 3) uint8 of the recorded states of ``rollout``.

    Each frame is the recorded tick nearest its time, put into ``plant``
    (``plant.reset(q_k, qd_k)``) and rendered offscreen: nothing is simulated. The plant's
    state (its ``MjData``, time and contacts included) is restored afterwards.

    Parameters
    ----------
    plant
        A :class:`~wbc.robots.Plant` (or ``FloatingPlant``) of the robot that made the
        rollout: the same joints, the same base; its scene (obstacles, the table, ...) is
        what is drawn around the robot.
    rollout
        A :class:`~wbc.control.Rollout` (``q``, ``qd``, ``times``).
    times
        The times (n,) [s] of the frames, within the recorded ``[t_0, t_N-1]`` (half a
        control step beyond its ends at most: nothing is moved onto them); ``None``:
        :func:`frame_times` ``(rollout, fps)``.
    fps
        Frames per second of simulated time [1/s], when ``times`` is ``None``.
    camera
        A :class:`Camera`, a camera name or index of the model (-1: MuJoCo's free camera),
        or ``None``: the model's first camera, else the free camera.
    width, height
        Image size [pixel], at most the model's offscreen buffer
        (``visual/global/offwidth``, ``offheight``).
    contacts
        Mark the contact points MuJoCo finds in each state.

    Raises
    ------
    InvalidInputError
        Not a plant or a rollout; a rollout of other joints or another base than the
        plant's; times outside the rollout (``times``); a bad ``fps``, camera or size.
    """
    if not isinstance(plant, Plant):
        raise InvalidInputError("plant", f"expected a wbc.robots.Plant, got {type(plant).__name__}")
    rollout = _check_rollout(rollout)
    if tuple(rollout.joint_names) != tuple(plant.joint_names):
        raise InvalidInputError(
            "rollout",
            f"its joints {rollout.joint_names} are not the plant's {plant.joint_names}",
        )
    if rollout.floating != bool(getattr(plant, "is_floating", False)):
        raise InvalidInputError(
            "rollout",
            f"a {'floating' if rollout.floating else 'fixed'}-base rollout for a "
            f"{'fixed' if rollout.floating else 'floating'}-base plant",
        )
    if not isinstance(contacts, bool | np.bool_):
        raise InvalidInputError("contacts", f"expected True or False, got {contacts!r}")
    ticks = _ticks(rollout, frame_times(rollout, fps) if times is None else times)
    model = plant.model
    width, height = as_int("width", width, 1), as_int("height", height, 1)
    offw, offh = model.vis.global_.offwidth, model.vis.global_.offheight
    if width > offw or height > offh:
        raise InvalidInputError(
            "width",
            f"image {width}x{height} does not fit the model's offscreen buffer {offw}x{offh}",
        )
    cam = _model_camera(model, camera)
    option = mujoco.MjvOption()
    option.flags[mujoco.mjtVisFlag.mjVIS_CONTACTPOINT] = bool(contacts)

    saved = copy.copy(plant.data)
    out = np.empty((ticks.shape[0], height, width, 3), dtype=np.uint8)
    renderer = mujoco.Renderer(model, height=height, width=width)
    try:
        for i, k in enumerate(ticks):
            plant.reset(rollout.q[k], rollout.qd[k])
            renderer.update_scene(plant.data, camera=cam, scene_option=option)
            out[i] = renderer.render()
    finally:
        renderer.close()
        mujoco.mj_copyData(plant.data, model, saved)
    return out


# ------------------------------------------------------------------------------ files
def _frame(name: str, frame, index: int | None = None) -> np.ndarray:
    where = name if index is None else f"{name}[{index}]"
    a = np.asarray(frame)
    if a.dtype != np.uint8:
        raise InvalidInputError(
            where, f"expected uint8 RGB values 0..255, got dtype {a.dtype} (not converted)"
        )
    if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ShapeError(where, f"expected an (H, W, 3) RGB image, got shape {a.shape}")
    return a


def _frame_list(name: str, frames) -> list[np.ndarray]:
    """``frames`` ((n, H, W, 3) uint8 or a sequence of (H, W, 3) uint8) as n images."""
    if isinstance(frames, np.ndarray):
        if frames.ndim != 4:
            raise ShapeError(name, f"expected (n, H, W, 3) frames, got shape {frames.shape}")
        items = list(frames)
    elif isinstance(frames, Sequence) and not isinstance(frames, str | bytes):
        items = list(frames)
    else:
        raise InvalidInputError(
            name, f"expected (n, H, W, 3) uint8 frames, got {type(frames).__name__}"
        )
    if not items:
        raise ShapeError(name, "expected at least one frame")
    return [_frame(name, f, i) for i, f in enumerate(items)]


def _target(path, suffix: str) -> Path:
    if not isinstance(path, str | os.PathLike):
        raise InvalidInputError("path", f"expected a file path, got {type(path).__name__}")
    p = Path(os.fspath(path))
    if p.suffix.lower() != suffix:
        raise InvalidInputError("path", f"expected a {suffix} file, got {str(p)!r}")
    if p.is_dir():
        raise InvalidInputError("path", f"{str(p)!r} is a folder")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError("path", f"cannot create the folder of {str(p)!r} ({exc})") from exc
    if not os.access(p.parent, os.W_OK):
        raise InvalidInputError("path", f"the folder of {str(p)!r} is not writable")
    return p


def _ffmpeg() -> str:
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise ImportError(
            "wbc.viz.save_video needs imageio-ffmpeg==0.8.1 (the wbc[experiments] extra; "
            "pip install imageio-ffmpeg==0.8.1): its wheel ships ffmpeg"
        ) from exc
    return imageio_ffmpeg.get_ffmpeg_exe()


def save_video(frames, path, fps: float = DEFAULT_FPS, *, crf: int = DEFAULT_CRF) -> Path:
    """Write ``frames`` as an H.264 MP4 at ``path``, atomically.

    Parameters
    ----------
    frames
        (n, H, W, 3) uint8 RGB, or a sequence of n (H, W, 3) uint8 images of one size; n >= 1,
        H and W even (H.264's 4:2:0 colour needs them so; the frames are never rescaled).
    path
        The ``.mp4`` file; its folder is created. A temporary file beside it is encoded,
        synced and renamed onto it: a reader never sees a half-written video.
    fps
        Frames per second [1/s], > 0; stored as the nearest fraction with a denominator of
        at most :data:`FPS_DENOMINATOR` (30 → 30/1, 1/0.03 → 100/3). ``fps`` equal to the
        rate the frames were rendered at (:func:`render_rollout`) plays in real time.
    crf
        x264's constant rate factor, 0 (lossless) to 51; 18 is visually lossless.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidInputError
        Frames that are not uint8 (``frames[i]``; never converted), not (H, W, 3), of
        different sizes, or of an odd size (``ShapeError``); a bad ``fps`` or ``crf``; a
        path that is not a ``.mp4`` file or cannot be written (``path``).
    MediaError
        ffmpeg failed (its message attached).
    ImportError
        imageio-ffmpeg is not installed.
    """
    items = _frame_list("frames", frames)
    h, w = items[0].shape[:2]
    for i, f in enumerate(items):
        if f.shape != items[0].shape:
            raise ShapeError(
                f"frames[{i}]", f"expected the shape of frames[0] {items[0].shape}, got {f.shape}"
            )
    if h % 2 or w % 2:
        raise ShapeError(
            "frames", f"H.264 (4:2:0) needs an even width and height, got {w}x{h} (W x H)"
        )
    fps = _check_fps(fps)
    crf = as_int("crf", crf, 0)
    if crf > 51:
        raise InvalidInputError("crf", f"expected an integer in [0, 51], got {crf}")
    p = _target(path, ".mp4")
    rate = Fraction(fps).limit_denominator(FPS_DENOMINATOR)
    exe = _ffmpeg()

    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    os.close(fd)
    cmd = [
        exe,
        "-nostdin",
        "-hide_banner",
        "-loglevel",
        "error",
        "-y",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        f"{rate.numerator}/{rate.denominator}",
        "-i",
        "-",
        "-an",
        "-c:v",
        "libx264",
        "-preset",
        "medium",
        "-crf",
        str(crf),
        "-pix_fmt",
        "yuv420p",
        "-movflags",
        "+faststart",
        "-f",
        "mp4",
        tmp,
    ]
    try:
        with tempfile.TemporaryFile() as err:
            proc = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err
            )
            broken = False
            try:
                for f in items:
                    try:
                        proc.stdin.write(np.ascontiguousarray(f).data)
                    except BrokenPipeError:  # ffmpeg stopped; its message says why
                        broken = True
                        break
                try:
                    proc.stdin.close()
                except BrokenPipeError:
                    broken = True
                code = proc.wait()
            finally:
                if proc.poll() is None:  # interrupted while writing
                    proc.kill()
                    proc.wait()
            if code != 0 or broken:
                err.seek(0)
                msg = err.read().decode("utf-8", "replace").strip()
                raise MediaError(f"ffmpeg failed writing {str(p)!r} (exit {code}): {msg}")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # as open() would (mkstemp makes it 0600)
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return p


def frames_grid(
    rows: Mapping[str, Sequence[np.ndarray] | np.ndarray],
    path,
    *,
    titles: Sequence[str] | None = None,
    suptitle: str | None = None,
    cell_width: float = 3.2,
    dpi: int = 100,
) -> Path:
    """A PNG figure of frames: one row per entry of ``rows``, one column per frame.

    Parameters
    ----------
    rows
        Label → frames, in the order the rows are drawn (e.g. a method's name → its
        frames at the same times as the other rows'). Every row has the same number of
        frames, each (H, W, 3) uint8 (:func:`render_rollout`'s output is one row).
    path
        The ``.png`` file; its folder is created; written atomically.
    titles
        One title per column (e.g. ``"t = 1.0 s"``), drawn above the top row; ``None``:
        none.
    suptitle
        A title over the whole figure.
    cell_width
        Width of one frame in the figure [inch], > 0; its height follows the first frame's
        aspect ratio.
    dpi
        Resolution [pixel / inch], an integer >= 10.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidInputError
        An empty ``rows``, a label that is not a string, rows of different lengths, frames
        that are not (H, W, 3) uint8 (``rows[label]``), ``titles`` of another length than
        a row, a bad ``cell_width`` or ``dpi``, a path that is not a ``.png`` file or cannot
        be written.
    ImportError
        matplotlib is not installed.
    """
    if not isinstance(rows, Mapping) or not rows:
        raise InvalidInputError("rows", "expected a non-empty mapping label -> frames")
    grid: list[tuple[str, list[np.ndarray]]] = []
    for label, frames in rows.items():
        if not isinstance(label, str):
            raise InvalidInputError("rows", f"expected string labels, got {label!r}")
        grid.append((label, _frame_list(f"rows[{label!r}]", frames)))
    ncols = len(grid[0][1])
    for label, frames in grid:
        if len(frames) != ncols:
            raise ShapeError(
                f"rows[{label!r}]",
                f"expected {ncols} frames (as rows[{grid[0][0]!r}]), got {len(frames)}",
            )
    if titles is not None:
        if isinstance(titles, str) or not isinstance(titles, Sequence):
            raise InvalidInputError("titles", f"expected a sequence of {ncols} strings")
        titles = [str(t) for t in titles]
        if len(titles) != ncols:
            raise ShapeError(
                "titles", f"expected {ncols} titles (one per column), got {len(titles)}"
            )
    if suptitle is not None and not isinstance(suptitle, str):
        raise InvalidInputError("suptitle", f"expected a string, got {suptitle!r}")
    cell_width = as_positive("cell_width", cell_width)
    dpi = as_int("dpi", dpi, 10)
    p = _target(path, ".png")

    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ImportError(
            "wbc.viz.frames_grid needs matplotlib (the wbc[experiments] extra)"
        ) from exc
    h0, w0 = grid[0][1][0].shape[:2]
    cell_height = cell_width * h0 / w0
    nrows = len(grid)
    fig = Figure(
        figsize=(ncols * cell_width + 0.4, nrows * cell_height + 0.3 * (titles is not None)),
        layout="constrained",
    )
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for r, (label, frames) in enumerate(grid):
        for c, img in enumerate(frames):
            ax = axes[r, c]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            for spine in ax.spines.values():
                spine.set_visible(False)
            if c == 0:
                ax.set_ylabel(label, fontsize=10)
            if r == 0 and titles is not None:
                ax.set_title(titles[c], fontsize=9)
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
    try:
        with atomic_open(p) as fh:
            fig.savefig(fh, format="png", dpi=dpi)
    except OSError as exc:
        raise InvalidInputError("path", f"cannot write {str(p)!r} ({exc})") from exc
    return p
