"""The named robots: a controller model, a simulation scene and their conventions."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from wbc.errors import InvalidInputError, ShapeError, UnknownNameError
from wbc.robots._args import as_step
from wbc.robots._floating import FloatingPlant
from wbc.robots._model import RobotModel
from wbc.robots._plant import Plant


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot by name: its Pinocchio model, its MuJoCo scene and its named frames.

    Attributes
    ----------
    name
        The registry name (``get_robot(name)``).
    model
        The controller-side model (Pinocchio).
    ee_frames
        End-effector frames, default first; each is a frame of ``model`` and a site of the
        MuJoCo scene with the same name.
    task_frames
        Every frame meant for tasks (the end effectors and e.g. ``"hip"``); each is also a
        MuJoCo site of the same name.
    q_home
        A home configuration (nq,) [rad] away from singularities and limits (read-only).
    description
        What the robot is, in one paragraph.
    contact_frames
        Named contact surfaces (e.g. ``"l_sole"``) → their point-contact frames (e.g. the
        four corners of the sole), each a frame of ``model`` and a MuJoCo site; empty for
        robots without foreseen contacts (see :class:`wbc.robots.ContactSet`).
    """

    name: str
    model: RobotModel
    ee_frames: tuple[str, ...]
    task_frames: tuple[str, ...]
    q_home: np.ndarray
    description: str
    _spec_factory: Callable[[], mujoco.MjSpec] = field(repr=False)
    contact_frames: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q_home = np.array(self.q_home, dtype=float)  # a private, read-only copy
        if q_home.shape != (self.model.nq,):
            raise ShapeError("q_home", f"expected shape ({self.model.nq},), got {q_home.shape}")
        q_home.setflags(write=False)
        object.__setattr__(self, "q_home", q_home)
        for frame in self.task_frames:
            self.model.frame_id(frame)  # UnknownNameError if the model lacks it
        contacts = {str(k): tuple(v) for k, v in dict(self.contact_frames).items()}
        for frames in contacts.values():
            for frame in frames:
                self.model.frame_id(frame)
        object.__setattr__(self, "contact_frames", contacts)

    @property
    def ee_frame(self) -> str:
        """The default end-effector frame: ``ee_frames[0]``."""
        return self.ee_frames[0]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The controlled joints, in the order of ``q`` (the same in both models)."""
        return self.model.joint_names

    def mj_spec(self) -> mujoco.MjSpec:
        """A fresh, editable MuJoCo specification of the scene (robot, actuators, sites,
        environment, cameras). Add obstacles to it and pass it to :meth:`plant`."""
        return self._spec_factory()

    def mj_model(self, timestep: float | None = None) -> mujoco.MjModel:
        """The compiled MuJoCo model of the scene.

        Parameters
        ----------
        timestep
            MuJoCo integration step [s]; ``None``: the scene's default.
        """
        spec = self.mj_spec()
        if timestep is not None:
            spec.option.timestep = as_step("timestep", timestep)
        return spec.compile()

    def plant(
        self,
        dt: float | None = None,
        *,
        timestep: float | None = None,
        spec: mujoco.MjSpec | None = None,
    ) -> Plant:
        """A torque-driven simulation of the robot, reset to :attr:`q_home` at rest.

        Parameters
        ----------
        dt
            Control step [s], a whole multiple of the MuJoCo timestep; ``None``: one
            timestep.
        timestep
            MuJoCo integration step [s]; ``None``: the scene's default.
        spec
            A scene from :meth:`mj_spec`, possibly edited; ``None``: a fresh one.
        """
        spec = self.mj_spec() if spec is None else spec
        if timestep is not None:
            spec.option.timestep = as_step("timestep", timestep)
        if self.model.is_floating:
            plant = FloatingPlant(spec.compile(), self.model.actuated_joint_names, dt=dt)
        else:
            plant = Plant(spec.compile(), self.model.joint_names, dt=dt)
        plant.reset(self.q_home)
        return plant

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.model.nv}, ee_frames={self.ee_frames})"


_REGISTRY: dict[str, Callable[..., Robot]] = {}


def register(name: str) -> Callable[[Callable[..., Robot]], Callable[..., Robot]]:
    """Decorator: register a builder ``f(**options) -> Robot`` under ``name``."""

    def deco(builder: Callable[..., Robot]) -> Callable[..., Robot]:
        _REGISTRY[name] = builder
        return builder

    return deco


def available_robots() -> list[str]:
    """Names accepted by :func:`get_robot`, sorted."""
    return sorted(_REGISTRY)


def get_robot(name: str, **options) -> Robot:
    """The robot registered as ``name``, built with its keyword ``options``.

    Raises
    ------
    UnknownNameError
        ``name`` is not one of :func:`available_robots`.
    InvalidInputError
        An option is unknown to that robot or has an invalid value.
    FileFormatError
        The robot's model files are missing or unreadable.
    """
    try:
        builder = _REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownNameError("name", name, list(_REGISTRY)) from None
    accepted = [
        p.name for p in inspect.signature(builder).parameters.values() if p.kind is p.KEYWORD_ONLY
    ]
    for key in options:
        if key not in accepted:
            raise InvalidInputError(
                key, f"robot {name!r} has no option {key!r}; its options are {accepted}"
            )
    return builder(**options)
