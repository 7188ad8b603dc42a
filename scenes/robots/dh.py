"""Serial arms from a standard Denavit–Hartenberg table: numpy kinematics and a URDF for PyBullet.

One table drives both the analytic model (forward kinematics, Jacobian) and the physics model,
so the two cannot drift apart.  Convention (standard / Spong DH): the transform from frame
``i-1`` to frame ``i`` is ``Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with
``theta_i = q_i + theta_offset_i``.

URDF layout: link ``link_i`` is rigidly attached to DH frame ``i-1`` turned by ``theta_i``; its
joint ``joint_i`` rotates about ``z`` of DH frame ``i-1``, and the fixed part
``Tz(d_i) Tx(a_i) Rx(alpha_i)`` becomes the origin of the next joint.  After the last joint a
fixed joint puts link ``flange`` on DH frame ``n``, and a fixed joint puts link ``tcp`` at the
tool offset.  Links are capsules along the segment ``(a_i, 0, d_i)`` of their own frame (a
sphere when that segment is empty) carrying the link mass with the inertia of a solid cylinder.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from skills.errors import ConfigurationError
from common.files import atomic_write

__all__ = ["DHJoint", "DHChain", "ScalarChain", "dh_transform", "urdf_from_dh", "urdf_file"]


@dataclass(frozen=True)
class DHJoint:
    """One revolute joint of a standard DH table, with its limits and simplified link body."""

    a: float
    d: float
    alpha: float
    theta_offset: float = 0.0
    lower: float = -math.pi
    upper: float = math.pi
    max_velocity: float = 1.0
    max_effort: float = 100.0
    mass: float = 1.0
    radius: float = 0.04  # capsule radius of the link body [m]


def dh_transform(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4 × 4 matrix."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


class DHChain:
    """Forward kinematics and the geometric Jacobian of a DH table, in the world frame.

    Parameters
    ----------
    joints:
        The DH rows, base to flange.
    world_from_base:
        Pose of DH frame 0 in the world (4 × 4).
    flange_from_tcp:
        Pose of the tool centre point in the flange frame (DH frame ``n``) (4 × 4).
    """

    def __init__(self, joints: Sequence[DHJoint], world_from_base: np.ndarray | None = None,
                 flange_from_tcp: np.ndarray | None = None):
        if len(joints) == 0:
            raise ConfigurationError("a DH chain needs at least one joint")
        self.joints = tuple(joints)
        self.world_from_base = np.eye(4) if world_from_base is None else np.array(world_from_base, dtype=float)
        self.flange_from_tcp = np.eye(4) if flange_from_tcp is None else np.array(flange_from_tcp, dtype=float)
        self._a = np.array([j.a for j in self.joints])
        self._d = np.array([j.d for j in self.joints])
        self._ca = np.cos([j.alpha for j in self.joints])
        self._sa = np.sin([j.alpha for j in self.joints])
        self._offset = np.array([j.theta_offset for j in self.joints])
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])

    @property
    def dof(self) -> int:
        return len(self.joints)

    def _check(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape[0] != self.dof:
            raise ConfigurationError(f"expected {self.dof} joint values, got {q.shape[0]}")
        return q

    def frames(self, q) -> list[np.ndarray]:
        """World poses of DH frames ``0 … n`` (``n + 1`` matrices)."""
        q = self._check(q)
        theta = q + self._offset
        ct, st = np.cos(theta), np.sin(theta)
        # all n link transforms in one array (one numpy call per entry, not per joint)
        ca, sa = self._ca, self._sa
        steps = np.zeros((self.dof, 4, 4))
        steps[:, 0, 0], steps[:, 0, 1], steps[:, 0, 2], steps[:, 0, 3] = ct, -st * ca, st * sa, self._a * ct
        steps[:, 1, 0], steps[:, 1, 1], steps[:, 1, 2], steps[:, 1, 3] = st, ct * ca, -ct * sa, self._a * st
        steps[:, 2, 1], steps[:, 2, 2], steps[:, 2, 3] = sa, ca, self._d
        steps[:, 3, 3] = 1.0
        out = [self.world_from_base]
        t = self.world_from_base
        for step in steps:
            t = t @ step
            out.append(t)
        return out

    def flange(self, q) -> np.ndarray:
        """World pose of the flange (DH frame ``n``)."""
        return self.frames(q)[-1]

    def tcp(self, q) -> np.ndarray:
        """World pose of the tool centre point."""
        return self.frames(q)[-1] @ self.flange_from_tcp

    def tcp_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """TCP pose and the 6 × n geometric Jacobian (linear rows first) in the world frame."""
        frames = self.frames(q)
        tcp = frames[-1] @ self.flange_from_tcp
        stacked = np.array(frames[:-1])  # (n, 4, 4): joint i turns about z of frame i-1
        z = stacked[:, :3, 2]
        r = tcp[:3, 3] - stacked[:, :3, 3]
        jac = np.empty((6, self.dof))
        jac[0] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1]  # z × r, written out (np.cross is slow)
        jac[1] = z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2]
        jac[2] = z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
        jac[3:] = z.T
        return tcp, jac


class ScalarChain:
    """The DH chain's TCP pose and Jacobian in plain Python floats.

    For a 6- or 7-joint chain numpy's per-call overhead on 4 × 4 arrays costs more than the
    arithmetic: the magnet rig (the WAM) and the tool rig (the UR3) solve their IK at every
    physics step (120 Hz), and this recurrence on the frames' columns (``x' = c x + s y``, ...)
    is about four times cheaper than :meth:`DHChain.tcp_and_jacobian`, with the same result to
    rounding.
    """

    def __init__(self, chain: DHChain):
        w = np.asarray(chain.world_from_base, dtype=float)
        self._base = ([float(v) for v in w[:3, 0]], [float(v) for v in w[:3, 1]], [float(v) for v in w[:3, 2]],
                      [float(v) for v in w[:3, 3]])
        self._rows = [(float(a), float(d), float(ca), float(sa), float(off)) for a, d, ca, sa, off in
                      zip(chain._a, chain._d, chain._ca, chain._sa, chain._offset)]
        f = np.asarray(chain.flange_from_tcp, dtype=float)
        self._flange_rot = [[float(v) for v in row] for row in f[:3, :3]]
        self._flange_pos = [float(v) for v in f[:3, 3]]

    def frames(self, q):
        """Columns (x, y, z, origin) of DH frames 0 … n-1 and the TCP's (rotation rows, position)."""
        bx, by, bz, bp = self._base
        x0, x1, x2 = bx
        y0, y1, y2 = by
        z0, z1, z2 = bz
        p0, p1, p2 = bp
        axes = []
        cos, sin = math.cos, math.sin
        for (a, d, ca, sa, off), qi in zip(self._rows, q):
            axes.append((z0, z1, z2, p0, p1, p2))
            th = qi + off
            c, s = cos(th), sin(th)
            nx0, nx1, nx2 = c * x0 + s * y0, c * x1 + s * y1, c * x2 + s * y2
            m0, m1, m2 = c * y0 - s * x0, c * y1 - s * x1, c * y2 - s * x2
            # the origin moves d along the old z and a along the new x
            p0, p1, p2 = p0 + a * nx0 + d * z0, p1 + a * nx1 + d * z1, p2 + a * nx2 + d * z2
            ny0, ny1, ny2 = ca * m0 + sa * z0, ca * m1 + sa * z1, ca * m2 + sa * z2
            z0, z1, z2 = ca * z0 - sa * m0, ca * z1 - sa * m1, ca * z2 - sa * m2
            x0, x1, x2, y0, y1, y2 = nx0, nx1, nx2, ny0, ny1, ny2
        (f00, f01, f02), (f10, f11, f12), (f20, f21, f22) = self._flange_rot
        t0, t1, t2 = self._flange_pos
        # TCP rotation = R_n @ R_f (columns of R_n: x, y, z), position = p_n + R_n t
        rot = ((x0 * f00 + y0 * f10 + z0 * f20, x0 * f01 + y0 * f11 + z0 * f21, x0 * f02 + y0 * f12 + z0 * f22),
               (x1 * f00 + y1 * f10 + z1 * f20, x1 * f01 + y1 * f11 + z1 * f21, x1 * f02 + y1 * f12 + z1 * f22),
               (x2 * f00 + y2 * f10 + z2 * f20, x2 * f01 + y2 * f11 + z2 * f21, x2 * f02 + y2 * f12 + z2 * f22))
        pos = (p0 + x0 * t0 + y0 * t1 + z0 * t2, p1 + x1 * t0 + y1 * t1 + z1 * t2, p2 + x2 * t0 + y2 * t1 + z2 * t2)
        return axes, rot, pos

    @staticmethod
    def jacobian_columns(axes, pos) -> list[tuple[float, ...]]:
        """The geometric Jacobian's columns (6-tuples, linear part first) from :meth:`frames`' output."""
        t0, t1, t2 = pos
        cols = []
        for z0, z1, z2, p0, p1, p2 in axes:
            r0, r1, r2 = t0 - p0, t1 - p1, t2 - p2
            cols.append((z1 * r2 - z2 * r1, z2 * r0 - z0 * r2, z0 * r1 - z1 * r0, z0, z1, z2))
        return cols

    @classmethod
    def jacobian(cls, axes, pos) -> np.ndarray:
        """The 6 × n geometric Jacobian (linear rows first) from :meth:`frames`' output."""
        return np.array(cls.jacobian_columns(axes, pos)).T


# --------------------------------------------------------------------------------------- URDF
_ZERO_ORIGIN = '<origin xyz="0 0 0" rpy="0 0 0"/>'


def _f(x: float) -> str:
    return repr(float(x))


def _xyz(v) -> str:
    return " ".join(_f(x) for x in v)


def rpy_from_matrix(rot: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (``R = Rz(yaw) Ry(pitch) Rx(roll)``) of a rotation matrix."""
    r = np.asarray(rot, dtype=float)
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    else:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def origin_xml(transform: np.ndarray) -> str:
    """A URDF ``<origin>`` element for a 4 × 4 transform."""
    return f'<origin xyz="{_xyz(transform[:3, 3])}" rpy="{_xyz(rpy_from_matrix(transform[:3, :3]))}"/>'


def inertial_xml(mass: float, inertia_diag: Sequence[float], origin: str) -> str:
    ixx, iyy, izz = (max(float(v), 1e-9) for v in inertia_diag)
    return (
        f"<inertial>{origin}<mass value=\"{_f(mass)}\"/>"
        f"<inertia ixx=\"{_f(ixx)}\" ixy=\"0\" ixz=\"0\" iyy=\"{_f(iyy)}\" iyz=\"0\" izz=\"{_f(izz)}\"/></inertial>"
    )


def _capsule_link(name: str, segment: np.ndarray, radius: float, mass: float, rgba: str) -> str:
    """A link whose body is a capsule from its origin to ``segment`` (a sphere if that is empty)."""
    length = float(np.linalg.norm(segment))
    if length < 1e-6:
        geometry = f'<sphere radius="{_f(radius)}"/>'
        origin = '<origin xyz="0 0 0" rpy="0 0 0"/>'
        i = 0.4 * mass * radius * radius
        inertia = (i, i, i)
    else:
        dx, dy, dz = segment / length
        yaw = math.atan2(dy, dx)
        pitch = math.atan2(math.hypot(dx, dy), dz)
        mid = segment / 2.0
        origin = f'<origin xyz="{_xyz(mid)}" rpy="0 {_f(pitch)} {_f(yaw)}"/>'
        geometry = f'<capsule radius="{_f(radius)}" length="{_f(length)}"/>'
        # solid cylinder of the capsule's full length: plausible, not a measured figure
        full = length + 2 * radius
        ixy = mass * (3 * radius**2 + full**2) / 12.0
        inertia = (ixy, ixy, 0.5 * mass * radius**2)
    return (
        f'<link name="{name}">{inertial_xml(mass, inertia, origin)}'
        f'<visual>{origin}<geometry>{geometry}</geometry>'
        f'<material name="{name}_mat"><color rgba="{rgba}"/></material></visual>'
        f"<collision>{origin}<geometry>{geometry}</geometry></collision></link>"
    )


def _point_link(name: str) -> str:
    """A massless-in-effect frame marker (PyBullet needs an inertial, so it gets a gram)."""
    return f'<link name="{name}">{inertial_xml(1e-3, (1e-7, 1e-7, 1e-7), _ZERO_ORIGIN)}</link>'


def urdf_from_dh(name: str, chain: DHChain, *, base_radius: float = 0.06, base_height: float = 0.04,
                 base_mass: float = 2.0, tool_xml: str = "", rgba: str = "0.65 0.67 0.70 1") -> str:
    """URDF text of ``chain`` (its ``world_from_base`` is NOT included; place the body at load).

    ``tool_xml`` holds extra links and joints (a gripper) whose root joint's parent is ``flange``.
    Link names: ``base_link``, ``link_1 … link_n``, ``flange``, ``tcp``; joints ``joint_1 … joint_n``.
    """
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">']
    base_geo = f'<cylinder radius="{_f(base_radius)}" length="{_f(base_height)}"/>'
    base_origin = f'<origin xyz="0 0 {_f(base_height / 2)}" rpy="0 0 0"/>'
    i_xy = base_mass * (3 * base_radius**2 + base_height**2) / 12.0
    parts.append(
        f'<link name="base_link">'
        # inertial frame on the link frame, so that PyBullet's base position is the DH frame 0
        f'{inertial_xml(base_mass, (i_xy, i_xy, 0.5 * base_mass * base_radius**2), _ZERO_ORIGIN)}'
        f'<visual>{base_origin}<geometry>{base_geo}</geometry>'
        f'<material name="base_mat"><color rgba="0.25 0.25 0.28 1"/></material></visual>'
        f"<collision>{base_origin}<geometry>{base_geo}</geometry></collision></link>"
    )
    parent = "base_link"
    previous = np.eye(4)  # fixed transform from the parent link's frame to this joint
    for i, j in enumerate(chain.joints, start=1):
        link = f"link_{i}"
        segment = np.array([j.a, 0.0, j.d])
        parts.append(_capsule_link(link, segment, j.radius, j.mass, rgba))
        # the DH offset theta_offset is a rotation about the joint axis before the fixed part
        joint_origin = previous @ dh_transform(0.0, 0.0, 0.0, j.theta_offset)
        parts.append(
            f'<joint name="joint_{i}" type="revolute"><parent link="{parent}"/><child link="{link}"/>'
            f'{origin_xml(joint_origin)}<axis xyz="0 0 1"/>'
            f'<limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="{_f(j.max_effort)}" '
            f'velocity="{_f(j.max_velocity)}"/>'
            f'<dynamics damping="0" friction="0"/></joint>'
        )
        previous = dh_transform(j.a, j.d, j.alpha, 0.0)
        parent = link
    parts.append(_point_link("flange"))
    parts.append(f'<joint name="flange_joint" type="fixed"><parent link="{parent}"/><child link="flange"/>'
                 f"{origin_xml(previous)}</joint>")
    parts.append(_point_link("tcp"))
    parts.append(f'<joint name="tcp_joint" type="fixed"><parent link="flange"/><child link="tcp"/>'
                 f"{origin_xml(chain.flange_from_tcp)}</joint>")
    parts.append(tool_xml)
    parts.append("</robot>\n")
    return "\n".join(parts)


def urdf_file(text: str, stem: str = "robot") -> str:
    """Write URDF ``text`` to a content-addressed file in the temp directory and return its path.

    PyBullet loads URDF from files only.  The name carries a hash of the text, so a cached file
    is always the model asked for; the write is atomic so parallel runs never see half a file.
    """
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    # One folder per user, and a cached file is reused only if it holds exactly this text.
    folder = os.path.join(tempfile.gettempdir(), f"therblig-urdf-{os.getuid()}")
    os.makedirs(folder, mode=0o700, exist_ok=True)
    path = os.path.join(folder, f"{stem}-{digest}.urdf")
    try:
        with open(path, encoding="utf-8") as fh:
            if fh.read() == text:
                return path
    except OSError:
        pass
    atomic_write(path, text)
    return path
