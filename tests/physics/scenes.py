"""Small hand-built hold scenes (a free object, a sphere in a fixed cradle, a pinched cube).

Each writes its meshes (trimesh primitives as OBJ) and a URDF into a directory and returns a
HoldScene, so that the tests go through the same engine code as a grasp result does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from sipcc_drake.physics import HoldContact, HoldLink, HoldRobot, HoldScene, make_object

G = 9.8


def _pose(p=(0.0, 0.0, 0.0), R=None) -> np.ndarray:
    X = np.eye(4)
    X[:3, 3] = p
    if R is not None:
        X[:3, :3] = R
    return X


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _write(mesh: trimesh.Trimesh, path: Path) -> Path:
    mesh.export(str(path), file_type="obj")
    return path


def _inertial(mass: float = 0.05) -> str:
    i = 1e-5
    return (
        f'<inertial><mass value="{mass}"/>'
        f'<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>'
    )


def cube_object(directory: Path, size: float = 0.04, mass: float = 0.1, X_WO=None):
    """Make a solid cube of edge size (m) and mass (kg), centred on its frame's origin."""
    path = _write(trimesh.creation.box(extents=[size] * 3), Path(directory) / "cube.obj")
    return make_object("cube", path, _pose() if X_WO is None else X_WO, mass)


def free_cube_scene(directory: Path, z: float = 1.0) -> HoldScene:
    """Make a 4 cm cube alone at height z (m): nothing holds it."""
    return HoldScene(
        object=cube_object(directory, X_WO=_pose((0.0, 0.0, z))),
        robot=None,
        gravity_W=np.array([0.0, 0.0, -G]),
        friction=0.5,
        source="free cube",
    )


def cradle_scene(
    directory: Path, radius: float = 0.05, mass: float = 0.5, tilt_deg: float = 40.0, friction: float = 0.5
) -> HoldScene:
    """Make a sphere of radius (m) resting in a V of two fixed pads, each tilted tilt_deg from horizontal.

    The pads touch the sphere (no gap, no overlap) at tilt_deg below its equator on either side.
    """
    directory = Path(directory)
    sphere = _write(trimesh.creation.icosphere(subdivisions=3, radius=radius), directory / "sphere.obj")
    pad_size = (0.08, 0.06, 0.01)  # x along the slope, y, thickness
    pad = _write(trimesh.creation.box(extents=pad_size), directory / "pad.obj")
    links, joints = [], []
    poses = {}
    for name, sign in (("left", -1.0), ("right", 1.0)):
        tilt = np.radians(tilt_deg)
        normal = np.array(
            [-sign * np.sin(tilt), 0.0, np.cos(tilt)]
        )  # the pad's face normal, toward the sphere
        touch = -radius * normal  # point of the sphere touching this pad
        centre = touch - 0.5 * pad_size[2] * normal
        R = _rot_y(-sign * tilt)  # the pad's z axis along normal
        assert np.allclose(R[:, 2], normal)
        poses[name] = _pose(centre, R)
        rpy = f"0 {-sign * tilt} 0"
        joints.append(
            f'<joint name="{name}_weld" type="fixed"><parent link="base"/><child link="{name}"/>'
            f'<origin xyz="{centre[0]} {centre[1]} {centre[2]}" rpy="{rpy}"/></joint>'
        )
        links.append(f'<link name="{name}">{_inertial()}</link>')
    urdf = directory / "cradle.urdf"
    urdf.write_text(
        f'<?xml version="1.0"?><robot name="cradle"><link name="base">{_inertial()}</link>'
        + "".join(links)
        + "".join(joints)
        + "</robot>"
    )
    robot = HoldRobot(
        urdf=urdf,
        X_WBase=_pose(),
        joint_positions={},
        links=tuple(HoldLink(name, pad, poses[name]) for name in ("left", "right")),
    )
    return HoldScene(
        object=make_object("sphere", sphere, _pose(), mass),
        robot=robot,
        gravity_W=np.array([0.0, 0.0, -G]),
        friction=friction,
        source="cradle",
    )


def pinch_scene(
    directory: Path, squeeze_N: float, friction: float = 0.5, mass: float = 0.1, size: float = 0.04
) -> HoldScene:
    """Make a cube of edge size (m) between two pads on prismatic fingers along x, pressed with squeeze_N.

    The fingers' joint q = 0 puts each pad's face on a side of the cube. The contacts give each
    pad's force on the cube: squeeze_N inward plus half the weight upward (friction), as a grasp
    result would; the cube holds when 2 * friction * squeeze_N exceeds m g.
    """
    directory = Path(directory)
    pad_extents = (0.01, 0.03, 0.03)
    pad = _write(trimesh.creation.box(extents=pad_extents), directory / "finger_pad.obj")
    half = size / 2
    links, joints, hold_links, contacts = [], [], [], []
    for name, sign in (("left", -1.0), ("right", 1.0)):
        centre = np.array([sign * (half + pad_extents[0] / 2), 0.0, 0.0])
        joints.append(
            f'<joint name="{name}_slide" type="prismatic"><parent link="base"/><child link="{name}"/>'
            f'<origin xyz="{centre[0]} 0 0"/><axis xyz="{-sign} 0 0"/>'
            f'<limit lower="-0.05" upper="0.05" effort="100" velocity="1"/></joint>'
        )
        links.append(f'<link name="{name}">{_inertial()}</link>')
        hold_links.append(HoldLink(name, pad, _pose(centre)))
        contacts.append(
            HoldContact(
                name, np.array([sign * half, 0.0, 0.0]), np.array([-sign * squeeze_N, 0.0, 0.5 * mass * G])
            )
        )
    urdf = directory / "pinch.urdf"
    urdf.write_text(
        f'<?xml version="1.0"?><robot name="pinch"><link name="base">{_inertial()}</link>'
        + "".join(links)
        + "".join(joints)
        + "</robot>"
    )
    robot = HoldRobot(
        urdf=urdf,
        X_WBase=_pose(),
        joint_positions={"left_slide": 0.0, "right_slide": 0.0},
        links=tuple(hold_links),
        contacts=tuple(contacts),
    )
    return HoldScene(
        object=cube_object(directory, size=size, mass=mass),
        robot=robot,
        gravity_W=np.array([0.0, 0.0, -G]),
        friction=friction,
        source="pinch",
    )
