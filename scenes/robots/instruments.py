"""The laparoscopic instruments the UR3 holds, and the UR3 carrying them: the one place of their figures.

Seed 000 §2.5, Table 1: the robot's tool is a forceps (stage 2), a clip applier (stage 4) and
scissors (stage 5), exchanged outside the abdomen.  All three share one shaft of
:data:`SHAFT_DIAMETER` × :data:`SHAFT_LENGTH` (5 mm × 33 cm, the size of common 5 mm
instruments) on a housing of :data:`HOUSING_LENGTH` fixed to the UR3's flange (our choice); the
tool centre point is the jaws' tip, :data:`TIP_FROM_FLANGE` along the flange's ``z``.  Jaw
sizes are typical of 5 mm instruments (our choice, not measured).

:data:`CLIP_TOLERANCES` says when a clip holds and when the scissors cut: the one place of those
tolerances (the scene's tissue judgement reads it; the skills never do).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenes.robots.dh import urdf_file, urdf_from_dh
from scenes.robots.model import ArmModel
from scenes.robots.ur3 import UR3_IK, UR3_JOINT_NAMES, UR3_SIM_MAX_TORQUE, ur3_joints, ur3_limits
from skills.laparoscopy import InstrumentSpec

__all__ = ["SHAFT_DIAMETER", "SHAFT_LENGTH", "HOUSING_LENGTH", "TIP_FROM_FLANGE", "INSTRUMENTS",
           "EXCHANGE_TIME", "ClipTolerances", "CLIP_TOLERANCES", "INSTRUMENT_RGBA", "ur3_instrument_model"]

#: The shaft [m]: 5 mm diameter, 33 cm from the housing to the jaws' tip.
SHAFT_DIAMETER = 0.005
SHAFT_LENGTH = 0.33
#: The instrument's housing between the UR3's flange and the shaft [m] (our choice).
HOUSING_LENGTH = 0.05
#: The tip (the tool centre point) from the flange along its z axis [m].
TIP_FROM_FLANGE = HOUSING_LENGTH + SHAFT_LENGTH
#: Only this much of the shaft is drawn, from the tip (as the surgeon's tool in the abdomen: the
#: tiny renderer pays a full-screen scan for every triangle that crosses the lens plane).
SHAFT_DRAWN = 0.11

#: Table 1's three instruments: jaw length (hinge to tip) and opening of the tips [m], and the
#: time of a full close [s].  The clip applier's opening takes the 10 mm renal vein.
INSTRUMENTS: dict[str, InstrumentSpec] = {
    "forceps": InstrumentSpec("forceps", "grasp", jaw_length=0.016, jaw_opening=0.012, close_time=0.4),
    "clip_applier": InstrumentSpec("clip_applier", "clip", jaw_length=0.014, jaw_opening=0.013, close_time=0.5),
    "scissors": InstrumentSpec("scissors", "cut", jaw_length=0.015, jaw_opening=0.012, close_time=0.4),
}
#: An exchange outside the trocar (the assistant's hands) takes this long [s] (our choice).
EXCHANGE_TIME = 3.0
#: Colours of the jaws by instrument (unsaturated: the endoscope's marker detector ignores them).
INSTRUMENT_RGBA: dict[str, tuple[float, float, float, float]] = {
    "forceps": (0.30, 0.32, 0.36, 1.0), "clip_applier": (0.55, 0.50, 0.40, 1.0), "scissors": (0.70, 0.70, 0.72, 1.0),
}


@dataclass(frozen=True)
class ClipTolerances:
    """When a clip holds and when the scissors cut (metres, degrees).

    A clip holds when, at the moment its jaws close, the vessel lies *fully inside the jaws*: its
    axis crosses the jaws' span with its whole cross-section between hinge and tip (``margin``
    to spare at either end) and within the open jaws' gap, and it runs *roughly perpendicular* to
    the jaws: at most ``max_tilt_deg`` between the vessel and the direction normal to both the
    shaft and the jaws' opening axis.  The scissors cut a vessel whose axis lies between their
    blades, tilted at most ``cut_max_tilt_deg``.  The forceps grasp a structure whose surface is
    within ``grasp_reach`` of the jaws' tip.
    """

    max_tilt_deg: float = 30.0
    margin: float = 0.0005
    cut_max_tilt_deg: float = 45.0
    grasp_reach: float = 0.002

    @property
    def min_alignment(self) -> float:
        return math.cos(math.radians(self.max_tilt_deg))

    @property
    def cut_min_alignment(self) -> float:
        return math.cos(math.radians(self.cut_max_tilt_deg))


#: The tolerances the scene judges clips and cuts by.
CLIP_TOLERANCES = ClipTolerances()


def _instrument_urdf() -> str:
    """The housing and the drawn part of the shaft, visual only, rooted at ``flange``.

    Nothing collides: the shaft passes the trocar through the wall (drawn, not cut), and tissue
    contacts are measured geometrically by the scene.  The jaws' colour shows the mounted instrument.
    """
    r = SHAFT_DIAMETER / 2
    housing = (f'<link name="housing"><inertial><origin xyz="0 0 {HOUSING_LENGTH / 2!r}" rpy="0 0 0"/>'
               f'<mass value="0.3"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>'
               f'<visual><origin xyz="0 0 {HOUSING_LENGTH / 2!r}" rpy="0 0 0"/><geometry><cylinder radius="0.018" '
               f'length="{HOUSING_LENGTH!r}"/></geometry><material name="housing_mat"><color rgba="0.15 0.2 0.35 1"/>'
               f'</material></visual></link>')
    shaft_at = TIP_FROM_FLANGE - SHAFT_DRAWN / 2
    shaft = (f'<link name="shaft"><inertial><origin xyz="0 0 {shaft_at!r}" rpy="0 0 0"/>'
             f'<mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-6"/></inertial>'
             f'<visual><origin xyz="0 0 {shaft_at!r}" rpy="0 0 0"/><geometry><cylinder radius="{r!r}" '
             f'length="{SHAFT_DRAWN!r}"/></geometry><material name="shaft_mat"><color rgba="0.55 0.56 0.58 1"/>'
             f'</material></visual></link>')
    jaw_at = TIP_FROM_FLANGE - 0.008
    jaws = (f'<link name="jaws"><inertial><origin xyz="0 0 {jaw_at!r}" rpy="0 0 0"/>'
            f'<mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>'
            f'<visual><origin xyz="0 0 {jaw_at!r}" rpy="0 0 0"/><geometry><box size="0.006 0.004 0.016"/></geometry>'
            f'<material name="jaws_mat"><color rgba="0.3 0.32 0.36 1"/></material></visual></link>')
    joints = "".join(f'<joint name="{n}_joint" type="fixed"><parent link="flange"/><child link="{n}"/>'
                     f'<origin xyz="0 0 0" rpy="0 0 0"/></joint>' for n in ("housing", "shaft", "jaws"))
    return housing + shaft + jaws + joints


def ur3_instrument_model() -> ArmModel:
    """The UR3 (its DH table and limits) with a laparoscopic instrument on its flange, TCP at the tip."""
    flange_from_tcp = np.eye(4)
    flange_from_tcp[2, 3] = TIP_FROM_FLANGE
    joints = ur3_joints()
    from scenes.robots.dh import DHChain

    chain = DHChain(joints, flange_from_tcp=flange_from_tcp)
    text = urdf_from_dh("ur3_instrument", chain, base_radius=0.064, base_height=0.04, base_mass=2.0,
                        tool_xml=_instrument_urdf())
    return ArmModel(name="ur3_instrument", joints=joints, joint_names=UR3_JOINT_NAMES, limits=ur3_limits(),
                    flange_from_tcp=flange_from_tcp, urdf_path=lambda: urdf_file(text, stem="ur3-instrument"),
                    max_torque=UR3_SIM_MAX_TORQUE, gripper=None, title="UR3 with a laparoscopic instrument",
                    home=None, ik=UR3_IK, branch=None, cameras=())
