"""The robot's URDF, generated from the MJCF (``model/nabi2.xml``), which stays the one source
(STYLE.md 7). No ROS.

rviz, Foxglove and robot_state_publisher-style tools read a URDF on ``robot_description``; the
build (nabi_msgs' CMakeLists) runs ``python -m nabi_model.urdf MJCF OUT`` and installs the file
as ``share/nabi_msgs/urdf/nabi2.urdf`` (`urdf_path`). The URDF is written from MuJoCo's compiled
model, so every default class, ``fromto`` and frame has been resolved by MuJoCo itself:

- a link per body of the robot (the subtree of ``base_link``; the world's bodies, the ground,
  are not the robot), named like the body, with its inertial (mass, centre of mass, principal
  inertia in its principal frame) and a visual per geom: box, cylinder, sphere, and a capsule
  as a cylinder with a sphere on each end (URDF has no capsule); MuJoCo's colours;
- a joint per hinge, named like it, parent body to child body at the body's placement: revolute
  with the MJCF range, or continuous where the hinge has no range (the knees); effort limit the
  joint's actuator force range, velocity limit the model's custom numeric
  ``max_joint_velocity_rad_s``; damping the MJCF's;
- a fixed joint and an empty link per site (``imu``, ``front_foot``, ``back_foot``), so that the
  feet and the IMU are frames of the tree too.

``base_link`` is the root: its pose in the world (``odom -> base_link``) is the estimator's to
publish, not a joint of the URDF. A hinge must sit at its body's origin (true of nabi2.xml: a URDF
link frame is its joint's frame); anything this generator cannot express raises ModelError.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from nabi_model.errors import ModelError
from nabi_model.names import BASE_BODY_NAME
from nabi_model.rotation import quat_wxyz_to_rpy, rotate_by_quat_wxyz

if TYPE_CHECKING:  # pragma: no cover - typing only
    import mujoco

URDF_RELPATH = Path("urdf") / "nabi2.urdf"
"""Path of the generated URDF inside the nabi_msgs share directory."""

VELOCITY_LIMIT_NUMERIC = "max_joint_velocity_rad_s"
"""The MJCF custom numeric that gives every hinge's URDF velocity limit (rad/s)."""


def _num(value: float) -> str:
    """A float as URDF text: 9 significant digits, no negative zero."""
    text = f"{float(value):.9g}"
    return "0" if text in ("-0", "0") else text


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def _origin(pos, quat_wxyz) -> str:
    return f'<origin xyz="{_vec(pos)}" rpy="{_vec(quat_wxyz_to_rpy(quat_wxyz))}"/>'


def robot_bodies(mj_model: mujoco.MjModel) -> list[int]:
    """Ids of the bodies of the robot (the subtree of BASE_BODY_NAME), in MuJoCo's order
    (parents before children)."""
    import mujoco
    base = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY_NAME)
    if base < 0:
        raise ModelError(f"robot model has no body {BASE_BODY_NAME!r}")
    return [b for b in range(mj_model.nbody) if mj_model.body_rootid[b] == base]


def _visuals(mj_model, body: int, materials: dict) -> list[str]:
    """<visual> elements of the geoms of `body`."""
    import mujoco
    out = []
    geom_type = mujoco.mjtGeom
    for g in range(mj_model.ngeom):
        if mj_model.geom_bodyid[g] != body:
            continue
        kind = mj_model.geom_type[g]
        size, pos, quat = mj_model.geom_size[g], mj_model.geom_pos[g], mj_model.geom_quat[g]
        rgba = tuple(round(float(c), 4) for c in mj_model.geom_rgba[g])  # (float32 in MuJoCo)
        material = materials.setdefault(rgba, f"rgba_{len(materials)}")
        shapes = []  # (geometry element, position in the body, quaternion)
        if kind == geom_type.mjGEOM_BOX:
            shapes.append((f'<box size="{_vec(2.0 * size)}"/>', pos, quat))
        elif kind == geom_type.mjGEOM_CYLINDER:
            shapes.append((f'<cylinder radius="{_num(size[0])}" length="{_num(2.0 * size[1])}"/>',
                           pos, quat))
        elif kind == geom_type.mjGEOM_SPHERE:
            shapes.append((f'<sphere radius="{_num(size[0])}"/>', pos, quat))
        elif kind == geom_type.mjGEOM_CAPSULE:
            # URDF has no capsule: the cylinder between the two centres and a sphere on each
            shapes.append((f'<cylinder radius="{_num(size[0])}" length="{_num(2.0 * size[1])}"/>',
                           pos, quat))
            for end in (1.0, -1.0):
                centre = pos + rotate_by_quat_wxyz(quat, [0.0, 0.0, end * size[1]])
                shapes.append((f'<sphere radius="{_num(size[0])}"/>', centre, quat))
        else:
            name = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"#{g}"
            kind_name = geom_type(kind).name.removeprefix("mjGEOM_").lower()
            raise ModelError(f"geom {name}: a {kind_name} has no URDF visual here (box, cylinder, "
                             "sphere, capsule)")
        for geometry, at, rotation in shapes:
            out.append(f'    <visual>\n      {_origin(at, rotation)}\n'
                       f'      <geometry>{geometry}</geometry>\n'
                       f'      <material name="{material}"/>\n    </visual>')
    return out


def _inertial(mj_model, body: int) -> str:
    ixx, iyy, izz = (_num(v) for v in mj_model.body_inertia[body])
    return (f'    <inertial>\n      {_origin(mj_model.body_ipos[body], mj_model.body_iquat[body])}\n'
            f'      <mass value="{_num(mj_model.body_mass[body])}"/>\n'
            f'      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>\n'
            f'    </inertial>')


def _velocity_limit_rad_s(mj_model) -> float:
    import mujoco
    numeric = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_NUMERIC, VELOCITY_LIMIT_NUMERIC)
    if numeric < 0:
        raise ModelError(f"robot model has no <numeric name={VELOCITY_LIMIT_NUMERIC!r}> (the "
                         "URDF's joint velocity limit)")
    adr = mj_model.numeric_adr[numeric]
    return float(mj_model.numeric_data[adr])


def _joint(mj_model, body: int, parent_name: str, child_name: str, velocity_limit: float) -> str:
    """The <joint> that carries `body` (one hinge at the body's origin) from its parent."""
    import mujoco
    joints = [j for j in range(mj_model.njnt) if mj_model.jnt_bodyid[j] == body]
    if len(joints) != 1 or mj_model.jnt_type[joints[0]] != mujoco.mjtJoint.mjJNT_HINGE:
        raise ModelError(f"body {child_name}: the URDF needs exactly one hinge per body of the legs")
    j = joints[0]
    name = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j)
    if np.any(np.abs(mj_model.jnt_pos[j]) > 1e-12):
        raise ModelError(f"joint {name}: not at its body's origin (a URDF link frame is its joint's)")
    limited = bool(mj_model.jnt_limited[j])
    if not mj_model.jnt_actfrclimited[j]:
        raise ModelError(f"joint {name}: no actuatorfrcrange (the URDF's effort limit)")
    effort = float(max(abs(v) for v in mj_model.jnt_actfrcrange[j]))
    limit = f'effort="{_num(effort)}" velocity="{_num(velocity_limit)}"'
    if limited:
        lower, upper = mj_model.jnt_range[j]
        limit = f'lower="{_num(lower)}" upper="{_num(upper)}" ' + limit
    dof = mj_model.jnt_dofadr[j]
    return (f'  <joint name="{name}" type="{"revolute" if limited else "continuous"}">\n'
            f'    <parent link="{parent_name}"/>\n    <child link="{child_name}"/>\n'
            f'    {_origin(mj_model.body_pos[body], mj_model.body_quat[body])}\n'
            f'    <axis xyz="{_vec(mj_model.jnt_axis[j])}"/>\n'
            f'    <limit {limit}/>\n'
            f'    <dynamics damping="{_num(mj_model.dof_damping[dof])}"/>\n  </joint>')


def urdf_from_mujoco(mj_model: mujoco.MjModel, source: str = "") -> str:
    """The URDF text of the robot in `mj_model` (see the module docstring). `source` is named in
    the header comment."""
    import mujoco

    def name_of(objtype, i):
        return mujoco.mj_id2name(mj_model, objtype, i)

    velocity_limit = _velocity_limit_rad_s(mj_model)
    bodies = robot_bodies(mj_model)
    materials: dict = {}
    links, joints = [], []
    for b in bodies:
        body_name = name_of(mujoco.mjtObj.mjOBJ_BODY, b)
        visuals = _visuals(mj_model, b, materials)
        links.append("\n".join([f'  <link name="{body_name}">', _inertial(mj_model, b), *visuals,
                                "  </link>"]))
        if b != bodies[0]:
            parent = name_of(mujoco.mjtObj.mjOBJ_BODY, mj_model.body_parentid[b])
            joints.append(_joint(mj_model, b, parent, body_name, velocity_limit))
    for s in range(mj_model.nsite):
        if mj_model.site_bodyid[s] not in bodies:
            continue
        site = name_of(mujoco.mjtObj.mjOBJ_SITE, s)
        parent = name_of(mujoco.mjtObj.mjOBJ_BODY, mj_model.site_bodyid[s])
        links.append(f'  <link name="{site}"/>')
        joints.append(f'  <joint name="{site}_site" type="fixed">\n    <parent link="{parent}"/>\n'
                      f'    <child link="{site}"/>\n'
                      f'    {_origin(mj_model.site_pos[s], mj_model.site_quat[s])}\n  </joint>')
    colours = [f'  <material name="{name}"><color rgba="{_vec(rgba)}"/></material>'
               for rgba, name in materials.items()]
    model_name = mj_model.names.split(b"\0", 1)[0].decode()  # <mujoco model="...">: first of the names
    header = ("<!-- Generated from " + (Path(source).name if source else "the MJCF")
              + " by nabi_model.urdf at build time: do not edit; edit the MJCF. -->")
    return "\n".join(['<?xml version="1.0"?>', header, f"<robot name={quoteattr(model_name)}>",
                      *colours, *links, *joints, "</robot>", ""])


def urdf_from_mjcf(path: str | os.PathLike | None = None) -> str:
    """The URDF text of the MJCF at `path` (default nabi_model.model.model_path())."""
    from nabi_model.model import load_mujoco, model_path
    resolved = Path(path) if path is not None else model_path()
    return urdf_from_mujoco(load_mujoco(resolved), source=str(resolved))


def urdf_path() -> Path:
    """The installed URDF (``share/nabi_msgs/urdf/nabi2.urdf``, found through the ament index).

    Raises:
        ModelError: nabi_msgs is not installed (no ament index) or has no URDF (not built).
    """
    from nabi_model.model import PACKAGE_NAME
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory(PACKAGE_NAME)) / URDF_RELPATH
    except (ImportError, LookupError, ValueError, OSError) as err:
        raise ModelError(f"cannot find the installed {URDF_RELPATH} ({err}): build the "
                         "workspace (scripts/nabi build)") from err
    if not path.is_file():
        raise ModelError(f"{path} does not exist: build the workspace (scripts/nabi build)")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nabi_model.urdf",
                                     description="write the URDF of an MJCF robot model")
    parser.add_argument("mjcf", help="the MJCF file (model/nabi2.xml)")
    parser.add_argument("output", help="the URDF file to write")
    args = parser.parse_args(argv)
    try:
        text = urdf_from_mjcf(args.mjcf)
    except ModelError as err:
        print(f"nabi_model.urdf: {err}", file=sys.stderr)
        return 2
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
