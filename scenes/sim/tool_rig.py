"""The UR3 holding a laparoscopic instrument through a trocar: :class:`skills.laparoscopy.ToolRig` in simulation.

A skill hands the rig a jerk-limited path in trocar coordinates (pitch, yaw, depth, roll).  At
every physics step the rig samples it, turns it into the instrument tip's pose
(:func:`skills.motion.rcm.tool_pose`) and that into joints by a few Newton steps of the UR3's
numpy kinematics from the previous answer (the full damped-least-squares solver only if they
fail), and the arm's drives follow that stream (an ordinary :class:`scenes.sim.arm.PyBulletArm`
trajectory).  Then, from the pose the *physics* produced:

* the **RCM error** — the distance between the shaft's axis and the trocar point — is measured
  while the shaft is in the trocar; above :data:`RCM_STOP_ERROR` the arm stops (a jerk-limited
  joint stop) and the rig's :meth:`~UR3ToolRig.fault` names the reason for good;
* the jaws open and close at the instrument's speed, an exchange outside the trocar runs its
  time, and every insertion of an instrument past the wall is an event (:attr:`events`,
  :attr:`insertions`);
* the tissue is judged by a :class:`scenes.worlds.surgical_field.SurgicalField`.

:meth:`UR3ToolRig.emergency_stop` brakes the instrument in trocar coordinates at once (the
shaft stays in the trocar) and refuses every later motion.
"""

from __future__ import annotations

import math
from array import array
from typing import Iterable, Mapping

import numpy as np
import pybullet as p
from scipy.linalg.lapack import dgesv as _gesv

from scenes.robots.instruments import (EXCHANGE_TIME, INSTRUMENT_RGBA, INSTRUMENTS, SHAFT_LENGTH,
                                       ur3_instrument_model)
from scenes.robots.dh import ScalarChain
from scenes.robots.kinematics import InverseKinematics, pose_error, pose_from_matrix
from scenes.sim.arm import PyBulletArm
from scenes.sim.world import World
from scenes.worlds.surgical_field import SurgicalField
from skills.errors import ConfigurationError, MotionError, UnreachableError
from skills.laparoscopy import InstrumentSpec, PortGeometry, Structure
from skills.motion.joint import plan_stop
from skills.motion.rcm import tool_pose, trocar_coordinates
from skills.robot import JointLimits, Pose

__all__ = ["UR3ToolRig", "TOOL_ARM_BASE_POSE", "TROCAR_LIMITS", "RCM_STOP_ERROR", "trocar_limits", "solve_square"]

#: The UR3's base (DH frame 0) beside the simulator, on the open (-y) side, on a 40 cm stand.
TOOL_ARM_BASE_POSE = Pose(np.array([0.10, -0.40, 0.40]))
#: Above this RCM error [m] the arm stops and the run fails.
RCM_STOP_ERROR = 0.005
#: Speed, acceleration and jerk of the trocar coordinates: pitch, yaw [rad/s…], depth [m/s…],
#: roll [rad/s…] (our choice: calm motion near tissue, well inside the UR3's joint limits).
TROCAR_MAX_VELOCITY = (0.5, 0.5, 0.10, 1.5)
TROCAR_MAX_ACCELERATION = (1.5, 1.5, 0.4, 4.0)
TROCAR_MAX_JERK = (15.0, 15.0, 4.0, 40.0)
#: Pitch and yaw stay within this tilt of straight down [rad].
MAX_TILT = 0.9
#: Newton steps of the per-step tracking IK before it falls back to the full solver; its tolerances.
TRACK_ITERATIONS = 4
TRACK_POSITION_TOLERANCE = 2e-7
TRACK_ORIENTATION_TOLERANCE = 2e-6
#: The full solver's answer may differ from the last one by at most this much per joint [rad].
TRACK_MAX_JUMP = 0.1
#: A first Newton step smaller than this [rad] is taken without a check (see ``UR3ToolRig._track``).
TRACK_SMALL_STEP = 0.01


def trocar_limits(retracted_depth: float, max_depth: float) -> JointLimits:
    """The trocar coordinates' limits for a depth range [m]."""
    return JointLimits(lower=np.array([-MAX_TILT, -MAX_TILT, retracted_depth - 0.005, -math.pi]),
                       upper=np.array([MAX_TILT, MAX_TILT, max_depth, math.pi]),
                       max_velocity=np.array(TROCAR_MAX_VELOCITY), max_acceleration=np.array(TROCAR_MAX_ACCELERATION),
                       max_jerk=np.array(TROCAR_MAX_JERK))


#: The limits of the standard port (see :class:`UR3ToolRig`), for reports.
TROCAR_LIMITS = trocar_limits(-0.035, SHAFT_LENGTH - 0.03)


class _Hold:
    """A path that stays at one point in trocar coordinates."""

    duration = 0.0

    def __init__(self, q):
        self._q = np.asarray(q, dtype=float)

    def at(self, t: float):
        z = np.zeros_like(self._q)
        return self._q, z, z


class _Stream:
    """The arm's joint trajectory: IK of the rig's current trocar path at each sample."""

    duration = 1.0e9  # the rig replaces the path, never the trajectory

    def __init__(self, rig: "UR3ToolRig"):
        self.rig = rig
        self.t0 = rig.world.time

    def at(self, t: float):
        q, qd = self.rig._joints_at(self.t0 + t)
        return q, qd, np.zeros_like(q)


def solve_square(a, b) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for the UR3's 6 × 6 Jacobian through LAPACK's ``dgesv`` directly
    (what numpy calls too, behind a generalised ufunc whose set-up cost ~7 us against ~1.6 us):
    the same answer, and a singular matrix raises numpy's ``LinAlgError`` as before.  Bit for bit
    the same as numpy's only while numpy's and scipy's OpenBLAS builds agree (both 0.3.30 when
    written; ``tests/test_tool_arm_scene.py`` pins it on the installed pair)."""
    a = np.asarray(a, dtype=float)
    if a.shape != (6, 6) or np.shape(b) != (6,):
        raise ValueError(f"solve_square solves a 6 x 6 system with a 6-vector, got {a.shape} and {np.shape(b)}")
    _, _, x, info = _gesv(a, b)
    if info > 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return x


class UR3ToolRig:
    """The UR3, its instrument, the trocar and the tissue it works on.

    Parameters
    ----------
    world:
        The world, with the abdomen built in it.
    trocar_point:
        The remote centre of motion (the port's centre, mid-wall) [m].
    wall_thickness:
        The abdominal wall's thickness [m] (the tip is *inside* once past its inner face).
    ready_target:
        A point the instrument points at while it waits inside (the hilum) [m].
    field:
        The tissue judge.
    instrument:
        The instrument mounted at the start; ``inserted`` starts it at the ready pose.
    """

    def __init__(self, world: World, trocar_point, wall_thickness: float, ready_target, field: SurgicalField,
                 instrument: str = "forceps", inserted: bool = False, base_pose: Pose = TOOL_ARM_BASE_POSE,
                 instruments: Mapping[str, InstrumentSpec] = INSTRUMENTS, ready_depth_inside: float = 0.06):
        if instrument not in instruments:
            raise ConfigurationError(f"unknown instrument {instrument!r}: choose one of {', '.join(instruments)}")
        self.world = world
        self.field = field
        self._instruments = dict(instruments)
        self.trocar = np.asarray(trocar_point, dtype=float)
        self._trocar = tuple(float(c) for c in self.trocar)
        half = wall_thickness / 2.0
        aim = trocar_coordinates(self.trocar, ready_target)
        ready = (float(aim[0]), float(aim[1]), half + ready_depth_inside, 0.0)
        self._port = PortGeometry(tuple(self.trocar), inside_depth=half + 0.005, retracted_depth=-(half + 0.02),
                                  ready=ready)
        self._limits = trocar_limits(self._port.retracted_depth, SHAFT_LENGTH - 0.03)
        self.model = ur3_instrument_model()
        self.kinematics = InverseKinematics(self.model.chain(base_pose.matrix()), self.model.limits, self.model.ik,
                                            name="the UR3")
        start = np.array(ready) if inserted else np.array([ready[0], ready[1], self._port.retracted_depth, 0.0])
        q0 = self._initial_q(start)
        self.arm = PyBulletArm(world, self.model, base_pose=base_pose, initial_positions=q0)
        self._tcp_link = self.arm.tcp_link
        self._jaws_link = self.arm.links["jaws"]
        self._q, self._q_t = q0.copy(), world.time
        self._qd = np.zeros_like(q0)
        self._path = _Hold(start)
        self._path_t0 = world.time
        self._fault = ""
        self._stop_pending = False
        self._wall_half = half
        self._instrument: str | None = instrument
        self._exchange_to: str | None = None
        self._exchange_done = math.inf
        self._jaws_closed = True
        self._opening = 0.0
        self._was_inside = inserted
        #: (time, "inserted"/"retracted"/"exchanged", instrument) in the order they happened.
        self.events: list[tuple[float, str, str]] = []
        self.insertions = 0
        #: RCM error [m] at every physics step with the shaft in the trocar.
        self.rcm_errors = array("d")
        self.ik_fallbacks = 0
        self._scalar = ScalarChain(self.kinematics.chain)
        # while the trocar path rests at coordinates whose last answer met the tolerances without a
        # step, the answer is that one again (_track would return it unchanged): no IK at all
        self._settled_at: tuple | None = None
        self._settled = False
        self._target = np.eye(4)
        self._paint(instrument)
        self.arm.execute(_Stream(self))
        world.add_step_callback(self._on_step)

    def _initial_q(self, coords) -> np.ndarray:
        target = pose_from_matrix(tool_pose(self.trocar, coords))
        # the elbow-up UR3 leaning over the simulator from its stand (a seed on that branch)
        seed = np.array([1.9, -1.0, -1.6, -1.7, 1.6, 0.0])
        return self.kinematics.solve(target, seed)

    # -- the per-step stream --------------------------------------------------------------------
    def _commanded(self, t: float):
        return self._path.at(min(max(t - self._path_t0, 0.0), self._path.duration))

    def _track(self, target: np.ndarray, q: np.ndarray) -> np.ndarray:
        """One Newton step from the previous answer per control step.

        The target moves by micrometres between steps, so one step from the last answer lands
        within nanometres; that residual is measured at the next step (its first Jacobian serves
        both), so one Jacobian per step suffices.  A large step or a residual above the tolerances
        is refined with more steps, and the full solver takes over if those fail.  The kinematics
        are plain floats (:class:`scenes.robots.dh.ScalarChain`, :func:`scenes.robots.kinematics.pose_error`):
        on six joints numpy's per-call overhead, not the arithmetic, was the cost.
        """
        fast = self._scalar
        t = target.tolist()  # one conversion to floats
        p_t, r_t = (t[0][3], t[1][3], t[2][3]), (t[0][:3], t[1][:3], t[2][:3])
        axes, rot, pos = fast.frames(q.tolist())
        for k in range(TRACK_ITERATIONS):
            e, ep, er = pose_error(p_t, r_t, rot, pos)
            if ep < TRACK_POSITION_TOLERANCE and er < TRACK_ORIENTATION_TOLERANCE:
                self._settled = k == 0  # the answer given stands: the same target gives it again
                return q
            # the UR3 is square: away from singularities J is invertible
            dq = solve_square(fast.jacobian(axes, pos), e)
            q = q + dq
            if k == 0 and float(np.max(np.abs(dq))) < TRACK_SMALL_STEP:
                return q  # its residual is second order in the step: checked at the next call
            axes, rot, pos = fast.frames(q.tolist())
        self.ik_fallbacks += 1
        start = q
        q = self.kinematics.solve(pose_from_matrix(target), q)
        if float(np.max(np.abs(q - start))) > TRACK_MAX_JUMP:  # another branch: the arm would swing
            raise UnreachableError(f"the instrument's pose is reachable only on another arm configuration "
                                   f"(a joint would jump {float(np.max(np.abs(q - start))):.2f} rad)")
        return q

    def _joints_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if abs(t - self._q_t) < 1e-9:
            return self._q, self._qd
        coords = self._commanded(t)[0]
        key = tuple(float(c) for c in coords)
        if key == self._settled_at:  # the path rests and the last answer met the tolerances there
            if t > self._q_t:
                self._qd = np.zeros_like(self._q)
                self._q_t = t
            return self._q, self._qd
        try:
            self._settled = False
            q = self._track(tool_pose(self.trocar, coords, self._target), self._q)
            self._settled_at = key if self._settled else None
        except UnreachableError as exc:
            self._stop(f"the UR3 cannot hold the instrument at trocar coordinates "
                       f"{np.round(coords, 4).tolist()}: {exc}")
            return self._q, self._qd
        if t > self._q_t:
            self._qd = (q - self._q) / (t - self._q_t)
            self._q, self._q_t = q, t
        return q, self._qd

    def _on_step(self, world: World) -> None:
        dt = world.timestep
        now = world.time
        if self._stop_pending:
            self._stop_pending = False
            self.arm.stop()
        # the jaws and the exchange
        spec = self._instruments.get(self._instrument) if self._instrument else None
        if spec is not None:
            rate = dt / spec.close_time
            self._opening = max(0.0, self._opening - rate) if self._jaws_closed else min(1.0, self._opening + rate)
        if self._exchange_to is not None and now >= self._exchange_done:
            self._instrument, self._exchange_to = self._exchange_to, None
            self._paint(self._instrument)
            self.events.append((now, "exchanged", self._instrument))
            spec = self._instruments[self._instrument]
        # the pose the physics produced
        state = p.getLinkState(self.arm.body, self._tcp_link, computeForwardKinematics=True,
                               physicsClientId=world.client)
        (tx, ty, tz), (qx, qy, qz, qw) = state[4], state[5]
        # the shaft's axis (the tip frame's z) from the quaternion, in scalars
        ax, ay, az = 2 * (qx * qz + qy * qw), 2 * (qy * qz - qx * qw), 1 - 2 * (qx * qx + qy * qy)
        norm = math.sqrt(ax * ax + ay * ay + az * az)  # the physics' quaternion is unit only to ~1e-7
        ax, ay, az = ax / norm, ay / norm, az / norm
        wx, wy, wz = self._trocar[0] - tx, self._trocar[1] - ty, self._trocar[2] - tz
        depth = -(wx * ax + wy * ay + wz * az)  # how far the tip lies beyond the trocar point along the shaft
        if 0.0 < depth < SHAFT_LENGTH:  # the shaft is in the trocar
            # |w × a|: the trocar point's distance from the axis, free of the cancellation in |w|² − depth²
            cx, cy, cz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax
            err = math.sqrt(cx * cx + cy * cy + cz * cz)
            self.rcm_errors.append(err)
            if err > RCM_STOP_ERROR and not self._fault:
                self._stop(f"RCM error {err * 1000:.1f} mm above {RCM_STOP_ERROR * 1000:.0f} mm: "
                           "the shaft left the trocar point, the arm stopped")
                self._stop_pending = False
                self.arm.stop()
        inside = depth >= self._port.inside_depth and self._instrument is not None
        if inside and not self._was_inside:
            self.insertions += 1
            self.events.append((now, "inserted", self._instrument))
        elif self._was_inside and not inside and depth < self._port.inside_depth:
            self.events.append((now, "retracted", self._instrument or ""))
        self._was_inside = inside
        inside_length = depth - self._wall_half  # the shaft's length beyond the wall's inner face
        if inside_length > 0.0 or spec is not None:
            rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            self.field.step(now, spec, rot, np.array(state[4]), inside_length, self._opening)

    def _stop(self, reason: str) -> None:
        """Latch the reason; the arm's joint stop is started by the next monitor step (never from
        inside the arm's own control call)."""
        if not self._fault:
            self._fault = reason
            self._stop_pending = True

    def _paint(self, name: str | None) -> None:
        rgba = INSTRUMENT_RGBA.get(name, (0.2, 0.2, 0.2, 1.0))
        p.changeVisualShape(self.arm.body, self._jaws_link, rgbaColor=list(rgba), physicsClientId=self.world.client)

    # -- ToolRig --------------------------------------------------------------------------------
    def time(self) -> float:
        return self.world.time

    def port(self) -> PortGeometry:
        return self._port

    def limits(self) -> JointLimits:
        return self._limits

    def state(self):
        q, v, a = self._commanded(self.world.time)
        return np.array(q, dtype=float), np.array(v, dtype=float), np.array(a, dtype=float)

    def follow(self, path) -> None:
        if self._fault:
            raise MotionError(f"the tool arm is halted: {self._fault}")
        end = np.asarray(path.at(path.duration)[0], dtype=float)
        if not self._limits.contains(end, tol=1e-6):
            raise MotionError(f"trocar goal {np.round(end, 4).tolist()} lies outside the instrument's range")
        self._path, self._path_t0 = path, self.world.time

    def fault(self) -> str:
        return self._fault

    def instrument(self) -> str | None:
        return self._instrument

    @property
    def inside(self) -> bool:
        """Whether an instrument is in the cavity (False from a retraction to the next insertion:
        the tool change)."""
        return self._was_inside

    def tip_position(self) -> tuple[float, float, float]:
        """The instrument's tip [m], as the physics last placed it."""
        state = p.getLinkState(self.arm.body, self._tcp_link, physicsClientId=self.world.client)
        return tuple(float(c) for c in state[4])

    def instruments(self) -> Mapping[str, InstrumentSpec]:
        return dict(self._instruments)

    def exchange(self, name: str) -> None:
        if name not in self._instruments:
            raise ConfigurationError(f"unknown instrument {name!r}: choose one of {', '.join(self._instruments)}")
        depth = self.state()[0][2]
        if depth > self._port.retracted_depth + 1e-4:
            raise MotionError(f"the {self._instrument} can be exchanged only outside the trocar (its tip is "
                              f"{depth * 1000:.0f} mm beyond the trocar point)")
        self._exchange_to, self._instrument = name, None
        self._exchange_done = self.world.time + EXCHANGE_TIME
        self._opening, self._jaws_closed = 0.0, True

    def exchange_time(self) -> float:
        return EXCHANGE_TIME

    def set_jaws(self, closed: bool) -> None:
        self._jaws_closed = bool(closed)

    def jaw_opening(self) -> float:
        return self._opening

    def structure(self, name: str) -> Structure:
        return self.field.structures[name]

    def structures(self) -> tuple[str, ...]:
        return tuple(self.field.structures)

    def grasped(self) -> str | None:
        return self.field.grasped

    def clips(self, vessel: str) -> tuple[float, ...]:
        return self.field.held_clips(vessel)

    def cuts(self, vessel: str) -> tuple[float, ...]:
        return tuple(self.field.cuts[vessel])

    def intend_contact(self, names: Iterable[str]) -> None:
        self.field.intend(names)

    # -- faults -----------------------------------------------------------------------------------
    def emergency_stop(self, reason: str = "emergency stop") -> None:
        """Brake the instrument now, in trocar coordinates (jerk-limited, the shaft stays in the
        trocar), and refuse all motion from here on."""
        if self._fault:
            return
        q, v, a = self.state()
        lim = self._limits
        self._path = plan_stop(q, np.clip(v, -lim.max_velocity, lim.max_velocity),
                               np.clip(a, -lim.max_acceleration, lim.max_acceleration), lim)
        self._path_t0 = self.world.time
        self._jaws_closed = self._opening < 0.5  # the jaws stay as they are
        self._fault = reason
