"""The real PR2 description from ``example-robot-data``, prepared for SAPIEN.

SAPIEN's URDF loader needs a few changes to the upstream file (measured, see
``shared/notes/sapien-pr2.md``):

* ``<transmission>`` blocks lack ``<type>`` and crash the loader: stripped.
* ``<gazebo>`` blocks would add dozens of sensor cameras: stripped.
* ``package://`` URIs are resolved against the installed share prefix (found at run time).
* The base is made holonomic: a fixed world root with virtual prismatic x, prismatic y
  and continuous yaw joints (driven), then prismatic z, revolute roll and revolute pitch
  (no drives, only damping) above ``base_footprint``: the planar drives move the base as
  ManiSkill moves its mobile bases, and gravity presses the base onto its wheels.
* The casters and wheels carry the base: upstream they are ``fixed`` and have no
  collision; here the four caster rotation joints and the eight wheel joints are
  ``continuous`` and each wheel collides as a sphere of radius :data:`WHEEL_RADIUS`
  (centred on the wheel's axle, so the base keeps its height and clearance).
* The finger tips collide as flat boxes (their hulls' bounding boxes): flat pads hold a
  pinched board without pivoting, where the rounded hulls touch at a few points.
* The single convex hull SAPIEN makes of ``base.stl`` is a 0.67 m cube that swallows a
  carried board; it is replaced by two boxes (the low base and the rear tower).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import logging
import os
from pathlib import Path

from lxml import etree

_log = logging.getLogger(__name__)

# The driven planar joints: odometry is their position (what the PR2's wheel odometry gives).
VIRTUAL_JOINTS = ("base_x_joint", "base_y_joint", "base_yaw_joint")
# Undriven: the base's height above the floor [m] and its roll and pitch [rad] (yaw frame).
SUSPENSION_JOINTS = ("base_z_joint", "base_roll_joint", "base_pitch_joint")
SUSPENSION_LIMITS = ((-1.5, 0.5), (-1.2, 1.2), (-1.2, 1.2))  # [m], [rad], [rad]

CASTERS = ("fl", "fr", "bl", "br")
CASTER_JOINTS = tuple(f"{c}_caster_rotation_joint" for c in CASTERS)
# Per caster: (left wheel, right wheel); the left wheel sits at +y of its caster's frame.
WHEEL_JOINTS = tuple((f"{c}_caster_l_wheel_joint", f"{c}_caster_r_wheel_joint") for c in CASTERS)
# The wheel collision sphere [m]: the axle's height above the floor (base_link at 0.051 m,
# the caster joint 0.0282 m above it). The real wheel is 0.074 m; the sphere keeps the
# upstream base height and its 0.051 m clearance.
WHEEL_RADIUS = 0.0792

# Base collision replacing the convex hull of base.stl: (size xyz, centre xyz) in base_link.
BASE_COLLISION_BOXES = (
    ((0.668, 0.668, 0.295), (0.0, 0.0, 0.1475)),
    ((0.086, 0.444, 0.361), (-0.293, 0.0, 0.4755)),
)


class DescriptionNotFound(RuntimeError):
    """The example-robot-data package (the PR2 URDF) is not installed."""


@functools.lru_cache(maxsize=1)
def share_prefix() -> Path:
    """The ``share/example-robot-data`` directory of the installed package."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise DescriptionNotFound(
            "the example-robot-data package is not installed (pip install example-robot-data)"
        ) from exc
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if parts[-3:] == ("pr2_description", "urdf", "pr2.urdf"):
            urdf = Path(str(dist.locate_file(f)))
            return urdf.parents[3]  # .../share/example-robot-data
    raise DescriptionNotFound("example-robot-data is installed but ships no pr2_description/urdf/pr2.urdf")


def upstream_urdf() -> Path:
    return share_prefix() / "robots" / "pr2_description" / "urdf" / "pr2.urdf"


def _add_link(root: etree._Element, name: str, mass: str = "0.01") -> None:
    link = etree.SubElement(root, "link", name=name)
    inertial = etree.SubElement(link, "inertial")
    etree.SubElement(inertial, "mass", value=mass)
    etree.SubElement(inertial, "inertia", ixx="1e-4", iyy="1e-4", izz="1e-4", ixy="0", ixz="0", iyz="0")


def _virtual_base(root: etree._Element) -> None:
    """Insert world -> x -> y -> yaw -> z -> roll -> pitch -> base_footprint."""
    etree.SubElement(root, "link", name="world")
    for name in ("base_x_link", "base_y_link", "base_yaw_link", "base_z_link", "base_roll_link"):
        _add_link(root, name)
    z_lim, roll_lim, pitch_lim = SUSPENSION_LIMITS
    chain = [
        ("base_x_joint", "prismatic", "world", "base_x_link", "1 0 0", (-1000.0, 1000.0)),
        ("base_y_joint", "prismatic", "base_x_link", "base_y_link", "0 1 0", (-1000.0, 1000.0)),
        ("base_yaw_joint", "continuous", "base_y_link", "base_yaw_link", "0 0 1", None),
        ("base_z_joint", "prismatic", "base_yaw_link", "base_z_link", "0 0 1", z_lim),
        ("base_roll_joint", "revolute", "base_z_link", "base_roll_link", "1 0 0", roll_lim),
        ("base_pitch_joint", "revolute", "base_roll_link", "base_footprint", "0 1 0", pitch_lim),
    ]
    for name, kind, parent, child, axis, limits in chain:
        joint = etree.SubElement(root, "joint", name=name, type=kind)
        etree.SubElement(joint, "parent", link=parent)
        etree.SubElement(joint, "child", link=child)
        etree.SubElement(joint, "axis", xyz=axis)
        etree.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        if limits is not None:
            etree.SubElement(joint, "limit", lower=str(limits[0]), upper=str(limits[1]), effort="1e7", velocity="10")


def _wheels_on_the_floor(root: etree._Element) -> None:
    """Casters turn, wheels roll, and each wheel collides as a sphere of WHEEL_RADIUS."""
    movable = set(CASTER_JOINTS) | {w for pair in WHEEL_JOINTS for w in pair}
    for joint in root.findall("joint"):
        if joint.get("name") in movable:
            joint.set("type", "continuous")
    for pair in WHEEL_JOINTS:
        for wheel_joint in pair:
            joint = root.find(f"joint[@name='{wheel_joint}']")
            child = joint.find("child") if joint is not None else None
            link = root.find(f"link[@name='{child.get('link')}']") if child is not None else None
            if link is None:
                raise DescriptionNotFound(f"pr2.urdf has no wheel link for {wheel_joint}")
            for col in link.findall("collision"):
                link.remove(col)
            col = etree.SubElement(link, "collision")
            etree.SubElement(col, "origin", xyz="0 0 0", rpy="0 0 0")
            etree.SubElement(etree.SubElement(col, "geometry"), "sphere", radius=str(WHEEL_RADIUS))


def _replace_base_collision(root: etree._Element) -> None:
    link = root.find("link[@name='base_link']")
    if link is None:
        raise DescriptionNotFound("pr2.urdf has no base_link")
    for col in link.findall("collision"):
        link.remove(col)
    for (sx, sy, sz), (cx, cy, cz) in BASE_COLLISION_BOXES:
        col = etree.SubElement(link, "collision")
        etree.SubElement(col, "origin", xyz=f"{cx} {cy} {cz}", rpy="0 0 0")
        geom = etree.SubElement(col, "geometry")
        etree.SubElement(geom, "box", size=f"{sx} {sy} {sz}")


def _box_finger_pads(root: etree._Element) -> None:
    """Collide the finger tips as flat pads (the bounding box of each tip's hull).

    The convex hull of the tip mesh touches a board at a few points of a rounded face, so a
    pinched board pivots in the grip; the real tips carry flat rubber pads.
    """
    import trimesh

    for link in root.findall("link"):
        name = link.get("name", "")
        if not name.endswith("finger_tip_link"):
            continue
        for col in link.findall("collision"):
            mesh_el = col.find("geometry/mesh")
            if mesh_el is None:
                continue
            mesh = trimesh.load(mesh_el.get("filename"), force="mesh")
            lo, hi = mesh.bounds
            origin = col.find("origin")
            rpy = origin.get("rpy", "0 0 0") if origin is not None else "0 0 0"
            roll = float(rpy.split()[0])
            center = 0.5 * (lo + hi)
            if abs(abs(roll) - 3.14159265359) < 1e-6:  # rotated about x by pi: y and z flip
                center = center * [1.0, -1.0, -1.0]
            size = hi - lo
            link.remove(col)
            new = etree.SubElement(link, "collision")
            etree.SubElement(new, "origin", xyz=" ".join(f"{v:.5f}" for v in center), rpy="0 0 0")
            geom = etree.SubElement(new, "geometry")
            etree.SubElement(geom, "box", size=" ".join(f"{v:.5f}" for v in size))


def prepared_urdf_text() -> str:
    """The PR2 URDF as SAPIEN should load it (see the module docstring)."""
    text = upstream_urdf().read_text()
    text = text.replace("package://example-robot-data/", str(share_prefix()) + "/")
    root = etree.fromstring(text.encode())
    for tag in ("transmission", "gazebo"):
        for el in root.findall(tag):
            root.remove(el)
    _replace_base_collision(root)
    _box_finger_pads(root)
    _wheels_on_the_floor(root)
    _virtual_base(root)
    return etree.tostring(root, encoding="unicode")


def write_prepared_urdf(directory: Path) -> Path:
    """Write the prepared URDF into ``directory`` (meshes are referenced by absolute path).

    The file is named by a hash of its text and written atomically (a temporary file,
    then rename): processes sharing the directory (other checkouts, parallel runs) never
    load each other's, or a half-written, description.
    """
    directory.mkdir(parents=True, exist_ok=True)
    text = prepared_urdf_text()
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    path = directory / f"pr2_sapien_{digest}.urdf"
    if not path.exists():
        tmp = directory / f".{path.name}.{os.getpid()}.tmp"
        tmp.write_text(text)
        tmp.replace(path)
        _log.debug("wrote %s", path)
    return path
