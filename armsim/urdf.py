"""An arm's URDF read as the chain the controller's model takes (docs/model.md §2.1): three
revolute joints from the root to the tip, each with its placement and axis, each moving link with
its inertial, fixed joints merged into the link they hang from.

The file is parsed by yourdfpy (meshes are not loaded). What a URDF says and this model cannot
hold is refused with the joint's or link's name: another number of moving joints, a prismatic,
planar or floating joint, a branch of moving joints, a moving link with no mass, Coulomb friction.
`Chain.parameters()` gives both FMUs' parameters for it (`structure` = 1, docs/interface.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armsim.tables import toml_value

# The chain's parameters that are vectors or tensors (docs/interface.md): a scenario gives all
# their values, since one value for every element would be another vector, not a scaled one.
VECTORS = frozenset(
    [f"joint{k}_{p}" for k in (1, 2, 3) for p in ("xyz", "rpy", "axis")]
    + [f"link{k}_{p}" for k in (1, 2, 3) for p in ("com", "rpy", "inertia")]
    + ["gravity", "damping", "tip_xyz"]
)
# URDF has no gravity; ROS's convention is z up.
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
MOVING = ("revolute", "continuous")
JOINTS = 3


class UrdfError(ValueError):
    """A URDF the model cannot take; the message names the joint or link and says what to change."""


@dataclass(frozen=True)
class Body:
    """A moving link with what is fixed to it: mass, centre of mass and inertia tensor about it
    [ixx, ixy, ixz, iyy, iyz, izz], both in the link's frame."""

    link: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class JointPlacement:
    """A moving joint: its frame in its parent body's frame (xyz, rpy) and its unit axis; its
    viscous damping [N.m.s/rad] and Coulomb friction [N.m], effort [N.m] and velocity [rad/s]
    limits (None where the file gives none)."""

    name: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    damping: float
    friction: float
    effort: float | None
    velocity: float | None


@dataclass(frozen=True)
class Chain:
    """The three joints and the three bodies they move, root to tip; the tip is the link at the
    end of the fixed joints below link 3 (link 3 itself where none or several hang from it), at
    `tip_xyz` in link 3's frame."""

    path: Path
    joints: tuple[JointPlacement, ...]
    bodies: tuple[Body, ...]
    tip: str
    tip_xyz: tuple[float, float, float]
    gravity: tuple[float, float, float] = DEFAULT_GRAVITY

    def parameters(self) -> dict:
        """The FMUs' parameters of this chain (docs/interface.md, `structure` = 1), by their array
        names, gravity left out (a URDF has none)."""
        out: dict = {"structure": 1}
        for k, (joint, body) in enumerate(zip(self.joints, self.bodies, strict=True), start=1):
            out[f"joint{k}_xyz"] = list(joint.xyz)
            out[f"joint{k}_rpy"] = list(joint.rpy)
            out[f"joint{k}_axis"] = list(joint.axis)
            out[f"link{k}_mass"] = body.mass
            out[f"link{k}_com"] = list(body.com)
            out[f"link{k}_rpy"] = [0.0, 0.0, 0.0]
            out[f"link{k}_inertia"] = list(body.inertia)
        d = [j.damping for j in self.joints]
        out["damping"] = [d[0], 0.0, 0.0, d[1], 0.0, d[2]]
        out["tip_xyz"] = list(self.tip_xyz)
        return out

    def model(self) -> dict:
        """The description arm-model's `Chain` takes (arm-model/src/chain.rs), as plain data."""
        return {
            "joints": [{"xyz": list(j.xyz), "rpy": list(j.rpy), "axis": list(j.axis)} for j in self.joints],
            "links": [
                {"mass": b.mass, "xyz": list(b.com), "rpy": [0.0, 0.0, 0.0], "inertia": list(b.inertia)}
                for b in self.bodies
            ],
            "gravity": list(self.gravity),
        }


def parameter_tables(chain: Chain) -> str:
    """The `[plant]` and `[controller]` tables of `chain` (`armsim urdf`): both FMUs take the same
    parameters, for any FMI tool or SSP ParameterSet, or `--controller` (its [controller] table)."""
    body = [f"{name} = {toml_value(value)}" for name, value in chain.parameters().items()]
    joints = ", ".join(f"{j.name}" for j in chain.joints)
    lines = [
        f"# The arm of {chain.path.name} (python -m armsim urdf): joints {joints}, tip {chain.tip}.",
        "# ArmPlant's and SdreController's parameters (docs/interface.md, structure = 1); gravity is the",
        "# FMUs' default, 9.81 m/s2 along -z (a URDF states none).",
        "[plant]",
        *body,
        "",
        "[controller]",
        *body,
    ]
    return "\n".join(lines) + "\n"


def _tip(path: Path, children: dict, last: str, name: str | None) -> tuple[str, np.ndarray]:
    """The tip link and its frame in link 3's (`last`'s) frame: the link `name` among those fixed
    to link 3, or the end of their line."""
    fixed: dict[str, np.ndarray] = {last: np.eye(4)}
    leaves, todo = [], [last]
    while todo:
        link = todo.pop()
        below = [j for j in children.get(link, []) if j.type == "fixed"]
        if not below:
            leaves.append(link)
        for joint in below:
            fixed[joint.child] = fixed[link] @ (np.eye(4) if joint.origin is None else joint.origin)
            todo.append(joint.child)
    if name is not None:
        if name not in fixed:
            raise UrdfError(
                f"{path}: tip = {name!r} is not link '{last}' or a link fixed to it "
                f"(those are: {', '.join(sorted(fixed))})"
            )
        return name, fixed[name]
    if len(leaves) > 1:
        raise UrdfError(
            f"{path}: several links are fixed below link '{last}' ({', '.join(sorted(leaves))}): "
            f'name the tip, tip = "LINK" beside urdf (armsim urdf --tip LINK)'
        )
    return leaves[0], fixed[leaves[0]]


def rpy_of(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF's roll, pitch, yaw of a rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll), accurate also
    near pitch ±π/2: yaw from R's first column, then pitch and roll from R turned back by it (at
    ±π/2 exactly, where only roll ∓ yaw is defined, yaw = 0)."""
    r = rotation
    yaw = math.atan2(r[1, 0], r[0, 0])
    cy, sy = math.cos(yaw), math.sin(yaw)
    pitch = math.atan2(-r[2, 0], cy * r[0, 0] + sy * r[1, 0])
    roll = math.atan2(sy * r[0, 2] - cy * r[1, 2], cy * r[1, 1] - sy * r[0, 1])
    return roll + 0.0, pitch + 0.0, yaw + 0.0  # no -0.0 in the tables


def _six(tensor: np.ndarray) -> tuple[float, ...]:
    return tuple(float(tensor[i, j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))


def _floats(values) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


class _Parts:
    """The inertials gathered into one body: each as (mass, centre, tensor about it), in the
    body's frame."""

    def __init__(self, link: str):
        self.link = link
        self.parts: list[tuple[float, np.ndarray, np.ndarray]] = []

    def add(self, inertial, to_body: np.ndarray):
        if inertial is None or not inertial.mass:
            return
        origin = np.eye(4) if inertial.origin is None else inertial.origin
        frame = to_body @ origin
        rotation = frame[:3, :3]
        tensor = np.asarray(inertial.inertia, dtype=float)
        self.parts.append((float(inertial.mass), frame[:3, 3], rotation @ tensor @ rotation.T))

    def _about(self, centre: np.ndarray):
        return [(m, c - centre, i) for m, c, i in self.parts]

    def body(self, joint: str) -> Body:
        mass = sum(m for m, _, _ in self.parts)
        if mass <= 0:
            raise UrdfError(
                f"link '{self.link}', moved by joint '{joint}', has no <inertial> with a mass > 0 "
                f"(nor has any link fixed to it): give it its mass, centre of mass and inertia"
            )
        com = sum(m * c for m, c, _ in self.parts) / mass
        # Parallel axes: each part's tensor moved from its centre to the body's.
        tensor = sum(i + m * (d @ d * np.eye(3) - np.outer(d, d)) for m, d, i in self._about(com))
        return Body(self.link, mass, _floats(com), _six(tensor))


def _robot(path: Path):
    """yourdfpy's Robot of the file, meshes not loaded."""
    import yourdfpy

    try:
        return yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        ).robot
    except Exception as e:  # yourdfpy raises whatever its XML parser does
        raise UrdfError(f"{path}: not a readable URDF ({e})") from e


def with_inertials(path: Path, tip: str | None, parameters: dict, out: Path) -> list[str]:
    """Writes the URDF at `path` to `out` with the moving links' inertials and the joints'
    damping of `parameters` (the FMUs' chain parameters, `armsim identify`'s table): each moving
    link takes the whole inertial of its body, the links fixed to it none. Returns what the file
    cannot hold: URDF's damping is per joint, so off-diagonal damping is left out (the table has it)."""
    import yourdfpy

    robot = _robot(path)
    chain = read(path, tip=tip, robot=robot)
    links = {link.name: link for link in robot.links}
    joints = {joint.name: joint for joint in robot.joints}
    children: dict[str, list] = {}
    for joint in robot.joints:
        children.setdefault(joint.parent, []).append(joint)
    for k, (joint, body) in enumerate(zip(chain.joints, chain.bodies, strict=True), start=1):
        todo = [j.child for j in children.get(body.link, []) if j.type == "fixed"]
        while todo:
            merged = todo.pop()
            links[merged].inertial = None
            todo += [j.child for j in children.get(merged, []) if j.type == "fixed"]
        origin = np.eye(4)
        origin[:3, :3] = rpy_matrix(parameters[f"link{k}_rpy"])
        origin[:3, 3] = parameters[f"link{k}_com"]
        i = parameters[f"link{k}_inertia"]
        tensor = np.array([[i[0], i[1], i[2]], [i[1], i[3], i[4]], [i[2], i[4], i[5]]])
        links[body.link].inertial = yourdfpy.Inertial(
            origin=origin, mass=parameters[f"link{k}_mass"], inertia=tensor
        )
        friction = joints[joint.name].dynamics.friction if joints[joint.name].dynamics else None
        joints[joint.name].dynamics = yourdfpy.Dynamics(
            damping=parameters["damping"][(0, 3, 5)[k - 1]], friction=friction
        )
    d = parameters["damping"]
    left_out = []
    if max(abs(d[n]) for n in (1, 2, 4)) > 1e-3 * max(abs(d[n]) for n in (0, 3, 5)):
        left_out.append(
            f"the damping's off-diagonal entries D12 {d[1]:.3g}, D13 {d[2]:.3g}, D23 {d[4]:.3g} "
            "N.m.s/rad (URDF's damping is per joint; the table holds them)"
        )
    yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False).write_xml_file(str(out))
    return left_out


def rpy_matrix(angles) -> np.ndarray:
    """URDF's R = Rz(yaw) Ry(pitch) Rx(roll) of (roll, pitch, yaw)."""
    roll, pitch, yaw = angles
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def read(path: str | Path, gravity=DEFAULT_GRAVITY, tip: str | None = None, robot=None) -> Chain:
    """The chain of the URDF at `path` (UrdfError if the model cannot take it), parsed here unless
    `robot` is its yourdfpy Robot already. The tip is the link `tip`, fixed to link 3; by default
    the end of the fixed joints below link 3, which must then be one line of links (link 3 itself
    where none hangs from it)."""
    path = Path(path)
    robot = robot or _robot(path)
    links = {link.name: link for link in robot.links}
    children: dict[str, list] = {}
    for joint in robot.joints:
        children.setdefault(joint.parent, []).append(joint)
    roots = [name for name in links if name not in {j.child for j in robot.joints}]
    if len(roots) != 1:
        raise UrdfError(f"{path}: a URDF is one tree with one root link; this one has roots {roots}")

    moving: list[tuple[object, np.ndarray, str | None]] = []  # (joint, placement, parent body)
    bodies: dict[str, _Parts] = {}

    def walk(link_name: str, body: str | None, to_body: np.ndarray):
        if body is not None:
            bodies[body].add(links[link_name].inertial, to_body)
        for joint in children.get(link_name, []):
            origin = np.eye(4) if joint.origin is None else joint.origin
            if joint.type == "fixed":
                walk(joint.child, body, to_body @ origin)
            elif joint.type in MOVING:
                moving.append((joint, to_body @ origin, body))
                bodies[joint.child] = _Parts(joint.child)
                walk(joint.child, joint.child, np.eye(4))
            else:
                raise UrdfError(
                    f"{path}: joint '{joint.name}' is {joint.type}; the controller's model takes revolute "
                    f"or continuous joints only (and fixed ones, which it merges)"
                )

    walk(roots[0], None, np.eye(4))
    if len(moving) != JOINTS:
        names = ", ".join(f"'{j.name}'" for j, _, _ in moving) or "none"
        raise UrdfError(
            f"{path}: the arm has {len(moving)} moving joints ({names}); the controller's model takes "
            f"exactly {JOINTS} revolute joints from the root to the tip"
        )
    for k, (joint, _, parent) in enumerate(moving):
        expected = None if k == 0 else moving[k - 1][0].child
        if parent != expected:
            sibling = next(j.name for j, _, p in moving if p == parent and j is not joint)
            where = f"link '{parent}'" if parent else "the root"
            raise UrdfError(
                f"{path}: joints '{sibling}' and '{joint.name}' both hang from {where}: the arm "
                f"branches, and the controller's model is one serial chain"
            )
    placements = []
    for joint, placement, _ in moving:
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        if not np.linalg.norm(axis) > 0:
            raise UrdfError(f"{path}: joint '{joint.name}' has a zero axis")
        dynamics, limit = joint.dynamics, joint.limit
        if dynamics is not None and float(dynamics.friction or 0.0):
            raise UrdfError(
                f"{path}: joint '{joint.name}' has Coulomb friction {dynamics.friction} N.m, which the "
                f'controller\'s model has not (only viscous damping): set friction="0" or remove it'
            )
        placements.append(
            JointPlacement(
                name=joint.name,
                xyz=_floats(placement[:3, 3]),
                rpy=rpy_of(placement[:3, :3]),
                axis=_floats(axis / np.linalg.norm(axis)),
                damping=float(dynamics.damping or 0.0) if dynamics else 0.0,
                friction=float(dynamics.friction or 0.0) if dynamics else 0.0,
                effort=float(limit.effort) if limit and limit.effort else None,
                velocity=float(limit.velocity) if limit and limit.velocity else None,
            )
        )
    tip, frame = _tip(path, children, moving[-1][0].child, tip)
    return Chain(
        path=path,
        joints=tuple(placements),
        bodies=tuple(bodies[j.child].body(j.name) for j, _, _ in moving),
        tip=tip,
        tip_xyz=_floats(frame[:3, 3]),
        gravity=_floats(gravity),
    )
