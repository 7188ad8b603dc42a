"""Robot-agnostic, jerk-limited motion generation with ruckig, one module per job.

* :mod:`skills.motion.trajectory` -- the trajectory types: :class:`JointTrajectory`, a chain of
  pieces (:class:`RuckigSegment`, :class:`PathSegment`) on one clock;
* :mod:`skills.motion.joint` -- joint-space planning with ruckig: ``plan_joint_motion``,
  ``plan_through`` (waypoints without stopping), ``plan_stop``;
* :mod:`skills.motion.cartesian` -- straight Cartesian lines (``plan_cartesian_line``) and the
  quaternion helpers (scipy's ``Rotation``);
* :mod:`skills.motion.limits` -- input checks and limit checks of sampled motion
  (``check_limits``, ``peak_jerk``, :class:`MotionInputError`).

Planning never returns a trajectory that breaks the limits it was given: ruckig guarantees
velocity, acceleration and jerk for its pieces, the position extrema of every piece are checked
against the joint range, straight lines are checked at dense samples, and a planner that cannot
comply raises :class:`~skills.errors.MotionError` (or a subclass) naming the joint.  The planners
need forward/inverse kinematics only as callables, so they run with any arm.  (The benchmark's
quintic baseline lives with its benchmark, :mod:`benchmarks.quintic`.)
"""
