"""The robot model: joint names and limits, and its kinematics for one configuration or a batch.

``load_robot`` accepts a built-in name (``config/robots/<name>.yaml``: ``irb2000``, ``amtec``, ``ur5e``,
``panda``, ``iiwa14``), a path to a robot YAML or a URDF file, or URDF text (a ``robot_description``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import NDArray

from gdls_ik.exceptions import InvalidInputError, RobotModelError
from gdls_ik.kinematics.chain import LinkFrame, SerialChain
from gdls_ik.kinematics.model_file import OPERATING_LIMITS, chain_yaml, operating_limits, parse_robot_yaml
from gdls_ik.kinematics.urdf import parse_urdf, urdf_chain
from gdls_ik.paths import config_dir

Array = NDArray[np.float64]


@cache
def builtin_limits(name: str) -> dict[str, float | None]:
    """The operating limits (:data:`OPERATING_LIMITS`) of a built-in robot, read without building its model
    (a trajectory asks for its robot's Δ); all None for a name that is not built in."""
    path = config_dir() / "robots" / f"{name}.yaml"
    if not name or "/" in name or not path.is_file():
        return dict.fromkeys(OPERATING_LIMITS)
    try:
        data = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (OSError, yaml.YAMLError) as error:
        raise RobotModelError(f"cannot read {path}: {error}") from None
    return operating_limits(data if isinstance(data, dict) else {}, str(path))


def builtin_robots() -> list[str]:
    """Names of the robot models shipped in ``config/robots``."""
    return sorted(p.stem for p in (config_dir() / "robots").glob("*.yaml"))


#: The smallest velocity limit a joint may have (rad/s, m/s for a prismatic joint), whatever the model's source
#: (URDF, model file, recording). A millionth of a radian a second turns a joint by less than a tenth of a degree
#: in a day: below that a limit says the joint does not move, not a speed to command it at; and the speed limit's
#: 1/v² stays at most 10¹², far from overflow (1e-300 overflowed it).
MIN_VELOCITY = 1e-6


@dataclass(frozen=True)
class Robot:
    """A serial arm with ``dof`` joints.

    Attributes:
        name: model name.
        joint_names: joint names in the model's order (the order of ``q`` and ``qdot``).
        chain: the kinematic chain (its FK + Jacobian run on the kernel, :mod:`gdls_ik.native`).
        lower, upper: joint position limits (rad or m; ±inf when unlimited).
        velocity_limit: per-joint speed limits (rad/s or m/s; inf when unknown).
        near_singular: a configuration close to a singularity (the tuner's default), if the model gives one.
        home: a default start configuration, if the model gives one.
        description: free text (source of the parameters).
        max_joint_velocity: Δ, the bound on ‖q̇‖ the arm is run with (rad/s; eq. 10), if the model states one.
        max_linear_speed, max_angular_speed: the tool's speed caps (m/s, rad/s) the tuner builds its twists
            from, if the model states them.
        links: the named links of the chain, name → :class:`~gdls_ik.kinematics.chain.LinkFrame` (the joint
            frame carrying it, or the base, and a fixed placement): for a URDF model every link rigidly attached
            to the base or to a chain joint's body (base_link and tip_link among them); for a model file the
            ``links`` it lists (none for the built-in DH models).
    """

    name: str
    joint_names: tuple[str, ...]
    chain: SerialChain
    lower: Array
    upper: Array
    velocity_limit: Array
    near_singular: Array | None = None
    home: Array | None = None
    description: str = ""
    max_joint_velocity: float | None = None
    max_linear_speed: float | None = None
    max_angular_speed: float | None = None
    links: Mapping[str, LinkFrame] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        n = self.chain.dof
        for label in ("lower", "upper", "velocity_limit"):
            value = np.array(getattr(self, label), dtype=float)
            if value.shape != (n,):
                raise RobotModelError(f"{self.name}: {label} must have {n} entries")
            value.setflags(write=False)
            object.__setattr__(self, label, value)
        if len(self.joint_names) != n:
            raise RobotModelError(f"{self.name}: {len(self.joint_names)} joint names for {n} joints")
        for name, speed in zip(self.joint_names, self.velocity_limit.tolist(), strict=True):
            if not speed >= MIN_VELOCITY:  # NaN fails too; inf: no limit (the speed limit divides by it)
                raise RobotModelError(
                    f"{self.name}: joint {name!r}: velocity limit {speed:g}, below the {MIN_VELOCITY:g} accepted here "
                    "(inf: none; a joint that slow does not move): give its speed limit"
                )
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        for name, link in self.links.items():
            if not isinstance(link, LinkFrame) or not (link.joint is None or 0 <= link.joint < n):
                raise RobotModelError(f"{self.name}: link {name!r} is not on a joint of the chain ({link!r})")
        object.__setattr__(self, "links", dict(self.links))  # a copy (a mapping proxy would not pickle)

    @property
    def dof(self) -> int:
        """Number of joints ``n``."""
        return self.chain.dof

    def forward_and_jacobian(self, q: Array) -> tuple[Array, Array]:
        """Tool pose and geometric Jacobian (base frame, rows [v; ω] at the tool point): ``q`` ``(n,)`` gives
        ``(4, 4), (6, n)``, ``(N, n)`` gives ``(N, 4, 4), (N, 6, n)`` (the chain's kernel loop).

        Raises:
            InvalidInputError: wrong shape, or NaN/inf in ``q``.
        """
        return self.chain.forward_and_jacobian(q)

    def forward(self, q: Array) -> Array:
        """Tool pose ``(4, 4)`` or ``(N, 4, 4)``."""
        return self.forward_and_jacobian(q)[0]

    def jacobian(self, q: Array) -> Array:
        """Geometric Jacobian ``(6, n)`` or ``(N, 6, n)``."""
        return self.forward_and_jacobian(q)[1]

    def link_pose(self, q: Array, name: str) -> Array:
        """Pose of the link ``name`` (one of :attr:`links`) in the base frame: ``T_k(q)·L``, with ``T_k`` the frame
        of the joint carrying it after its motion and ``L`` its fixed placement (``L`` alone for a link fixed to
        the base). ``q`` ``(n,)`` gives ``(4, 4)``, ``(N, n)`` gives ``(N, 4, 4)`` (the chain's kernel loop).

        Raises:
            InvalidInputError: ``name`` is not a link of the chain, or ``q`` is not finite of the right shape.
        """
        link = self.links.get(name)
        if link is None:
            known = ", ".join(list(self.links)[:8]) + (", …" if len(self.links) > 8 else "")
            raise InvalidInputError(f"{name!r} is not a link of {self.name}'s chain (links: {known or 'none'})")
        if link.joint is not None:
            return self.chain.joint_frame(q, link.joint, link.placement)
        shape = np.shape(q)
        if len(shape) == 2:  # checked by the kernel with the base's first joint, which needs no motion
            self.chain.joint_frame(q, 0)
            return np.broadcast_to(link.placement, (shape[0], 4, 4)).copy()
        self.chain.joint_frame(q, 0)
        return link.placement.copy()

    def to_yaml(self) -> str:
        """A self-contained ``convention: chain`` model that :func:`load_robot` reads back exactly."""
        limits = {k: getattr(self, k) for k in OPERATING_LIMITS}
        return chain_yaml(
            self.name,
            self.chain,
            self.joint_names,
            self.lower,
            self.upper,
            self.velocity_limit,
            self.near_singular,
            self.home,
            limits,
            self.links,
        )


def _from_yaml_text(text: str, source: str) -> Robot:
    fields = parse_robot_yaml(text, source)
    return Robot(
        name=fields["name"],
        joint_names=fields["joint_names"],
        chain=fields["chain"],
        lower=fields["lower"],
        upper=fields["upper"],
        velocity_limit=fields["velocity"],
        near_singular=fields["near_singular"],
        home=fields["home"],
        description=fields["description"],
        **{k: fields[k] for k in OPERATING_LIMITS},
        links=fields["links"],
    )


def _from_urdf_text(text: str, base_link: str | None, tip_link: str | None, source: str = "URDF text") -> Robot:
    try:
        parsed = parse_urdf(text)  # first: a file that is no URDF says so, whatever the links
    except RobotModelError as error:
        raise RobotModelError(f"{source}: {error}") from None
    if not base_link or not tip_link:
        raise RobotModelError(f"{source}: a URDF model needs base_link and tip_link (the chain's first and tool links)")
    model = urdf_chain(text, base_link, tip_link, parsed)
    return Robot(
        name=model.robot_name,
        joint_names=model.joint_names,
        chain=model.chain,
        lower=model.lower,
        upper=model.upper,
        velocity_limit=model.velocity,
        description=f"URDF {model.robot_name}: {base_link} -> {tip_link}",
        links=model.links,
    )


def robot_from_urdf(text: str, base_link: str | None, tip_link: str | None, source: str = "URDF text") -> Robot:
    """The robot of URDF ``text`` only (a ``robot_description``: never taken as a robot name, a path or model
    YAML, which :func:`load_robot` would read — a file the sender names, of any size).

    Raises:
        RobotModelError: text that is no XML, or a URDF refused (see :func:`load_robot`).
    """
    if not text.lstrip().startswith("<"):
        shown = text.strip()[:60]
        raise RobotModelError(f"{source} is no URDF (a URDF is XML, starting with '<'): {shown!r}")
    return _from_urdf_text(text, base_link, tip_link, source)


def load_robot(spec: str | Path, base_link: str | None = None, tip_link: str | None = None) -> Robot:
    """Load a robot: a built-in name, a ``.yaml``/``.urdf`` path, URDF text, or model YAML text.

    A string with a newline is text, not a name or path: URDF if it starts with ``<``, else model YAML (what
    :meth:`Robot.to_yaml` writes, e.g. a recording's ``robot_model``).

    Raises:
        RobotModelError: unknown name, missing file, or a malformed model (the message says which part).
    """
    text = str(spec)
    if text.lstrip().startswith("<"):
        return _from_urdf_text(text, base_link, tip_link)
    if isinstance(spec, str) and "\n" in spec:
        return _from_yaml_text(spec, "robot model text")
    path = Path(text)
    if path.suffix == "" and "/" not in text:
        candidate = config_dir() / "robots" / f"{text}.yaml"
        if not candidate.is_file():
            raise RobotModelError(f"unknown robot {text!r}; built-in robots: {', '.join(builtin_robots())}")
        path = candidate
    if path.is_dir():
        raise RobotModelError(f"robot model {path} is a folder, not a model file (.yaml or .urdf)")
    if not path.exists():
        raise RobotModelError(f"robot model file {path} does not exist")
    if not path.is_file():
        raise RobotModelError(f"robot model {path} is not a regular file")
    try:
        content = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise RobotModelError(f"cannot read {path}: {error}") from None
    if path.suffix in (".urdf", ".xml") or content.lstrip().startswith("<"):
        return _from_urdf_text(content, base_link, tip_link, str(path))
    return _from_yaml_text(content, str(path))
