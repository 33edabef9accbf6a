"""Robot descriptions: one URDF text read identically by pinocchio and by MuJoCo, plus named frames.

A :class:`Description` is what a scene and a kinematic model are both built from: the URDF (with a
``world`` root link and fixed joints to each base), the named frames (MuJoCo sites / pinocchio
frames), the mesh directories, and which joints belong to which arm or hand. Builders:
``drivers.descriptions.panda.dual_panda`` (system B), ``drivers.descriptions.allegro.arm_hand``
(system C), ``drivers.descriptions.torso_dual_arm.torso_dual_arm`` (system A).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from ambidex.errors import ConfigError
from skills.kinematics.model import FrameSpec, RobotModel


@dataclass(frozen=True)
class Description:
    """A robot description shared by the simulation and the kinematic model.

    Attributes:
        name: description name (e.g. ``dual_panda``).
        urdf: URDF text; its root link is ``world``, fixed to the world frame.
        frames: named frames; each becomes a MuJoCo site on the body named ``parent``.
        mesh_dirs: directories ``package://`` mesh URIs are resolved against.
        arms: arm name -> its joint names, base to tip (e.g. ``{"left": ("left_panda_joint1",
            ...)}``). For a torso robot the shared torso joint is listed under ``torso``.
        hands: hand name -> its finger joint names (empty for tips without fingers).
        q_home: joint name -> home position [rad or m] (a collision-free ready pose).
        collision_excludes: link pairs whose contacts the simulation ignores (MuJoCo
            ``<exclude>``), for collision primitives of the upstream description that overlap
            where the real parts do not.
        notes: where the description comes from and what is approximate.
    """

    name: str
    urdf: str
    frames: tuple[FrameSpec, ...]
    mesh_dirs: tuple[str, ...] = ()
    arms: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    hands: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    q_home: Mapping[str, float] = field(default_factory=dict)
    notes: str = ""
    collision_excludes: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "frames", tuple(self.frames))
        object.__setattr__(self, "mesh_dirs", tuple(str(d) for d in self.mesh_dirs))
        object.__setattr__(
            self, "arms", MappingProxyType({k: tuple(v) for k, v in self.arms.items()})
        )
        object.__setattr__(
            self, "hands", MappingProxyType({k: tuple(v) for k, v in self.hands.items()})
        )
        object.__setattr__(
            self, "q_home", MappingProxyType({k: float(v) for k, v in self.q_home.items()})
        )
        object.__setattr__(
            self, "collision_excludes", tuple((a, b) for a, b in self.collision_excludes)
        )

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of the named frames (== MuJoCo site names)."""
        return tuple(f.name for f in self.frames)

    def frame(self, name: str) -> FrameSpec:
        """The named frame.

        Raises:
            ConfigError: unknown frame; the message lists the frames.
        """
        for f in self.frames:
            if f.name == name:
                return f
        raise ConfigError(
            f"{self.name}: unknown frame {name!r}; frames are {list(self.frame_names)}"
        )

    def robot_model(self) -> RobotModel:
        """A pinocchio model of the whole description (all arms and hands)."""
        return RobotModel.from_urdf(self.urdf, self.frames)

    def arm_model(self, arm: str) -> RobotModel:
        """A pinocchio model with only ``arm``'s joints movable (others locked at neutral).

        Raises:
            ConfigError: unknown arm; the message lists the arms.
        """
        if arm not in self.arms:
            raise ConfigError(f"{self.name}: unknown arm {arm!r}; arms are {sorted(self.arms)}")
        return self.robot_model().reduced(self.arms[arm])
