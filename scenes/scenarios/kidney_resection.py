"""The kidney-resection scene (seed 000 §2.5, Fig. 8): both arms over the abdominal simulator,
and a smoke run of the six stages' tool actions, hand-written (not gesture-driven).

:func:`surgical_scene` builds the building block a protocol runs on: the abdomen
(:mod:`scenes.worlds.abdomen`) with the WAM's magnetic camera rig (as ``endoscope-follow`` has it,
optional), the UR3 holding the instrument through the robot's trocar
(:class:`scenes.sim.tool_rig.UR3ToolRig`) and the tissue judge
(:class:`scenes.worlds.surgical_field.SurgicalField`) — with the RCM error, the clip and cut rule
and the instrument's contacts measured at every physics step.  A tree binds to it with
``BehaviourTree(root).setup(arm=scene.camera, markers=MARKER_RGB, tool=scene.tool)``
(:meth:`SurgicalScene.bind`).  :class:`ToolFault` injects "clip dropped" or "e-stop" at a time or
at the n-th tool event; :meth:`SurgicalScene.before_tick` fires them and
:meth:`SurgicalScene.report` gives the figures a run reports.

:class:`KidneyResectionSmoke` (a :class:`scenes.runner.Scenario`) runs :func:`smoke_tree`: the
tool actions of Table 1 in order — forceps in, grasp and retract the kidney (stage 2); clip
applier in, two clips on the patient's side and one on the specimen's of the ureter, the renal
artery and the renal vein (stage 4); scissors in, cut the three between their clips (stage 5);
instrument out (stage 6); the camera shows the hilum and then the overview.  The protocol's
compiled tree replaces this sequence later.

The robot's trocar is :data:`scenes.worlds.abdomen.ROBOT_TOOL_PORT`: above the hilum's medial side, where the shaft
meets the ureter and both vessels at most 26° from perpendicular at every clip place (23° at
those the smoke run uses; the clip tolerance is 30°) (the clip applier's jaws must
cross them; the port of the previous issue, at the simulator's lateral corner, met the vessels
almost along their length).  The UR3 and the surgeon's kinematic forearm may overlap in space
(neither collides with anything).  The UR3 and the WAM do not collide in the physics either
(nothing plans the two arms apart yet; a collision would knock the shaft off its trocar): the
ticks at which they overlap are counted (``arm_overlap_ticks``, by stage and by link pair, with
the box of the magnet's positions meanwhile).  The view presets keep clear (:func:`check_views_clear`),
but while ``EndoscopeFollow`` tracks the tool in stages 4 and 5 the WAM's wrist links (4-7) come
down over the UR3's last wrist link (link_6), which sits on the shaft's line beyond the trocar
(where the RCM puts it, whatever the UR3's base): docs/protocol.md has the clearance map.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import py_trees

from scenes.runner import Episode, Scenario
from skills.errors import ConfigurationError

__all__ = ["PHYSICS_HZ", "TICK_HZ", "FAULT_EFFECTS", "TOOL_EVENTS", "ToolFault", "SurgicalScene",
           "surgical_scene", "smoke_tree", "KidneyResectionSmoke", "VESSEL_ORDER"]

#: Physics steps and behaviour-tree ticks per simulated second (the camera needs 120 Hz).
PHYSICS_HZ = 120.0
TICK_HZ = 30.0
#: The order the smoke run clips and cuts in (the artery before the vein, as surgeons do).
VESSEL_ORDER = ("ureter", "renal_artery", "renal_vein")
#: What a fault can do, and the tool events it can wait for.
FAULT_EFFECTS = ("clip-dropped", "e-stop")
TOOL_EVENTS = ("inserted", "clip", "cut")


@dataclass
class ToolFault:
    """``effect`` (``clip-dropped`` or ``e-stop``) at ``at_s`` of the run, or when the ``nth`` tool
    event ``on_event`` (``inserted``, ``clip``, ``cut``) has happened.  ``vessel`` narrows a dropped clip."""

    effect: str
    at_s: float | None = None
    on_event: str | None = None
    nth: int = 1
    vessel: str | None = None
    fired_at: float | None = None
    outcome: str = ""

    def __post_init__(self) -> None:
        if self.effect not in FAULT_EFFECTS:
            raise ConfigurationError(f"unknown fault {self.effect!r}: choose one of {', '.join(FAULT_EFFECTS)}")
        if (self.at_s is None) == (self.on_event is None):
            raise ConfigurationError("a tool fault needs exactly one trigger: at_s or on_event")
        if self.on_event is not None and self.on_event not in TOOL_EVENTS:
            raise ConfigurationError(f"unknown tool event {self.on_event!r}: choose one of {', '.join(TOOL_EVENTS)}")
        if self.at_s is not None and not (math.isfinite(self.at_s) and self.at_s >= 0):
            raise ConfigurationError(f"a fault's time must be finite and >= 0 s, got {self.at_s}")
        if self.nth < 1:
            raise ConfigurationError(f"nth must be >= 1, got {self.nth}")


@dataclass
class SurgicalScene:
    """The built scene: world, abdomen, tissue judge, tool arm, camera rig (or ``None``), faults."""

    world: object
    abdomen: object
    field: object
    tool: object
    camera: object | None
    faults: list[ToolFault] = field(default_factory=list)
    start_time: float = 0.0
    surgeon: object | None = None
    #: ticks at which the UR3 and the WAM overlapped (they do not collide in the physics)
    arm_overlap_ticks: int = 0
    #: per overlapping link pair ("UR3 link/WAM link") the ticks it overlapped in
    overlap_links: dict = field(default_factory=dict)
    #: the magnet's positions on the wall while the arms overlapped: [x_min, x_max, y_min, y_max] [m]
    overlap_magnet_box: list = field(default_factory=lambda: [math.inf, -math.inf, math.inf, -math.inf])
    #: the glove's fingers (:class:`scenes.worlds.glove_hand.GloveHand`) when the scene was built with a hand
    glove_hand: object | None = None

    def bind(self, root) -> py_trees.trees.BehaviourTree:
        """A tree over ``root`` set up with both arms."""
        from scenes.worlds.abdomen import MARKER_RGB

        tree = py_trees.trees.BehaviourTree(root)
        tree.setup(arm=self.camera, markers=MARKER_RGB, tool=self.tool)
        return tree

    def event_count(self, kind: str) -> int:
        if kind == "inserted":
            return self.tool.insertions
        if kind == "clip":
            return sum(1 for _, what in self.field.log if what.startswith("clip holds"))
        return sum(len(c) for c in self.field.cuts.values())

    def before_tick(self) -> None:
        """Count the ticks at which the arms overlap; fire the faults whose trigger has come
        (called before every tick)."""
        now = self.world.time
        if self.camera is not None:
            import pybullet as p

            found = p.getClosestPoints(self.tool.arm.body, self.camera.arm.body, 0.0, physicsClientId=self.world.client)
            if found:
                self.arm_overlap_ticks += 1
                self._note_overlap(found)
        for fault in self.faults:
            if fault.fired_at is not None:
                continue
            due = (now - self.start_time >= fault.at_s) if fault.at_s is not None else \
                self.event_count(fault.on_event) >= fault.nth
            if not due:
                continue
            fault.fired_at = now
            if fault.effect == "clip-dropped":
                fault.outcome = self.field.drop_clip(fault.vessel, now)
            else:
                self.emergency_stop()
                fault.outcome = "both arms halted"

    def _note_overlap(self, found) -> None:
        """Which links overlap (UR3 link / WAM link, ticks) and where the magnet was then (the box
        of its positions on the wall): where a keep-out region would have to go."""
        import pybullet as p

        c = self.world.client
        names = lambda body, link: "base" if link < 0 else \
            p.getJointInfo(body, link, physicsClientId=c)[12].decode()  # noqa: E731
        for pair in {(x[3], x[4]) for x in found}:
            key = f"{names(self.tool.arm.body, pair[0])}/{names(self.camera.arm.body, pair[1])}"
            self.overlap_links[key] = self.overlap_links.get(key, 0) + 1
        x, y = (float(v) for v in np.asarray(self.camera.magnet_state()[0], float)[:2])
        box = self.overlap_magnet_box
        self.overlap_magnet_box = [min(box[0], x), max(box[1], x), min(box[2], y), max(box[3], y)]

    def emergency_stop(self, reason: str = "emergency stop") -> None:
        """Halt both arms at once: the tool brakes in trocar coordinates, the magnet along the wall."""
        self.tool.emergency_stop(reason)
        if self.camera is not None:
            self.camera.emergency_stop(reason)

    def report(self) -> dict:
        """The tool arm's figures (the keys of the kidney-resection command's JSON)."""
        e = np.asarray(self.tool.rcm_errors, dtype=float) * 1000.0
        f = self.field
        unintended = [c for c in f.contacts if not c.intended]
        return {
            "rcm_error_max_mm": round(float(e.max()), 4) if len(e) else 0.0,
            "rcm_error_p99_mm": round(float(np.percentile(e, 99)), 4) if len(e) else 0.0,
            "rcm_samples": int(len(e)),
            "clips": {v: [round(s, 3) for s in f.held_clips(v)] for v in f.vessels},
            "clips_fired": f.clips_fired,
            "clips_dropped": f.clips_dropped,
            "cuts": {v: [round(s, 3) for s in f.cuts[v]] for v in f.vessels},
            "unsafe_cuts": len(f.unsafe_cuts),
            "cut_rule_breaches": len(f.breaches),
            "contacts": len(f.contacts),
            "unintended_contacts": len(unintended),
            "unintended": [{"time_s": round(c.time - self.start_time, 3), "body": c.body, "instrument": c.instrument}
                           for c in unintended],
            "instrument_events": [{"time_s": round(t - self.start_time, 3), "event": k, "instrument": n}
                                  for t, k, n in self.tool.events],
            "tool_fault": self.tool.fault() or None,
            "arm_overlap_ticks": self.arm_overlap_ticks,
            "arm_overlap_links": dict(sorted(self.overlap_links.items())),
            "arm_overlap_magnet_box": [round(v, 4) for v in self.overlap_magnet_box] if self.overlap_links else None,
            "faults": [{"effect": x.effect, "fired_at_s": None if x.fired_at is None else round(x.fired_at - self.start_time, 3),
                        "outcome": x.outcome} for x in self.faults],
            "field_log": [(round(t - self.start_time, 3), what) for t, what in f.log],
        }


def _structures():
    from scenes.worlds.abdomen import HILUM, KIDNEY
    from skills.laparoscopy import Structure

    out = {n: Structure(n, t.start, t.end, t.radius) for n, t in HILUM.items()}
    cx, cy, cz = KIDNEY["centre"]
    h = KIDNEY["half_length"]
    out["kidney"] = Structure("kidney", (cx, cy - h, cz), (cx, cy + h, cz), KIDNEY["radius"])
    return out


@contextmanager
def surgical_scene(seed: int = 0, camera: bool = True, instrument: str = "forceps", inserted: bool = False,
                   faults: Sequence[ToolFault] = (), start_view: str = "overview",
                   hand=None) -> Iterator[SurgicalScene]:
    """Build the scene (see the module docstring); the world closes when the block ends.

    ``camera=False`` leaves the WAM out (tests of the tool arm); ``inserted`` starts the
    ``instrument`` at the ready pose inside instead of outside the trocar.  ``hand`` (a
    :class:`gestures.glove.hand_model.HandMorphology`) gives the surgeon's hand the glove's own
    jointed fingers (:class:`scenes.worlds.glove_hand.GloveHand`) instead of the palm's finger blocks.
    """
    from scenes.sim.tool_rig import UR3ToolRig
    from scenes.sim.world import World
    from scenes.worlds.abdomen import (BOWEL, HILUM, HILUM_CENTRE, ROBOT_TOOL_PORT, VIEW_PRESETS, WALL_THICKNESS,
                                       WALL_Z, build_abdomen)
    from scenes.worlds.surgical_field import SurgicalField

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigurationError(f"seed must be a non-negative integer, got {seed!r}")
    if start_view not in VIEW_PRESETS:
        raise ConfigurationError(f"unknown view {start_view!r}: choose one of {', '.join(VIEW_PRESETS)}")
    faults = list(faults)
    py_trees.blackboard.Blackboard.clear()
    world = World(timestep=1.0 / PHYSICS_HZ)
    try:
        abdomen = build_abdomen(world, fingers=hand is None)
        glove_hand = None
        if hand is not None:
            from scenes.worlds.glove_hand import GloveHand

            glove_hand = GloveHand(world, hand)
        abdomen.place_surgeon((0.15, -0.09, 0.17), (-0.16, -0.11, 0.14))  # hand and tool resting near their ports
        field_ = SurgicalField(world, _structures(), tuple(HILUM),
                               [(f"bowel_{i}", c, r) for i, (c, r) in enumerate(BOWEL)])
        trocar = (ROBOT_TOOL_PORT[0], ROBOT_TOOL_PORT[1], WALL_Z + WALL_THICKNESS / 2)
        tool = UR3ToolRig(world, trocar, WALL_THICKNESS, HILUM_CENTRE, field_, instrument=instrument,
                          inserted=inserted)
        rig = None
        if camera:
            from scenes.scenarios.endoscope_follow import FRAME_HZ, MAGNET_REGION
            from scenes.sim.magnet_rig import WamMagnetRig
            from skills.endoscope import ViewPreset

            views = {**VIEW_PRESETS, **SURGICAL_VIEW_PRESETS}
            presets = {k: ViewPreset(tuple(v["xy"]), float(v["fov_deg"])) for k, v in views.items()}
            start = presets[start_view]
            rig = WamMagnetRig(world, WALL_Z, WALL_THICKNESS, start.xy, MAGNET_REGION, presets,
                               fov_deg=start.fov_deg, rate_hz=FRAME_HZ, seed=int(seed))
            _no_arm_collisions(world, tool.arm.body, rig.arm.body)
            world.run_for(0.5)  # the camera settles on the wall under the magnet
        yield SurgicalScene(world, abdomen, field_, tool, rig, faults, start_time=world.time, glove_hand=glove_hand)
    finally:
        world.close()


#: The surgical scene's own view presets (over :data:`scenes.worlds.abdomen.VIEW_PRESETS`): the hilum
#: is shown from its cranial side, where the WAM's wrist stays clear of the UR3 working at the
#: hilum.  From ``endoscope-follow``'s hilum spot, (0.02, 0.03) — 7 cm from the robot's trocar —
#: the WAM's wrist came down through the UR3's wrist link (22 mm deep at the clip places).
SURGICAL_VIEW_PRESETS: dict[str, dict] = {"hilum": {"xy": (0.04, 0.09), "fov_deg": 70.0}}
#: The least distance the two arms' bodies must keep at a view preset [m] (they do not collide in
#: the physics, so nothing else would keep them apart; :func:`check_views_clear`).
ARM_CLEARANCE_M = 0.01


def _work_envelope(scene: "SurgicalScene") -> list[np.ndarray]:
    """Trocar coordinates of the instrument at work inside: its ready pose and its tip at the
    kidney and along the middle of every hilar structure (where it grasps, clips and cuts)."""
    from scenes.worlds.abdomen import HILUM, KIDNEY
    from skills.motion.rcm import trocar_coordinates

    port = scene.tool.port()
    points = [np.asarray(t.start) + s * (np.asarray(t.end) - np.asarray(t.start))
              for t in HILUM.values() for s in (0.2, 0.5, 0.8)]
    points.append(np.asarray(KIDNEY["centre"], float) + np.array([KIDNEY["radius"], 0.0, 0.0]))
    return [np.asarray(port.ready, float)] + [trocar_coordinates(scene.tool.trocar, q) for q in points]


def arm_clearance(scene: "SurgicalScene", xy, tool_poses) -> float:
    """The least distance [m] between the UR3's and the WAM's bodies (negative: how deep they
    overlap) with the WAM's magnet at ``xy`` on the wall and the UR3's instrument at each of
    ``tool_poses`` (trocar coordinates).  Both arms are posed kinematically and put back."""
    import pybullet as p

    tool, rig, c = scene.tool, scene.camera, scene.world.client

    def joints(arm):
        return [p.getJointState(arm.body, j, physicsClientId=c)[:2] for j in arm.joint_indices]

    def pose(arm, q, qd=None):
        for k, j in enumerate(arm.joint_indices):
            p.resetJointState(arm.body, j, float(q[k]), 0.0 if qd is None else float(qd[k]), physicsClientId=c)

    saved = {id(a): joints(a) for a in (tool.arm, rig.arm)}
    try:
        pose(rig.arm, rig.kinematics.inverse(rig._magnet_matrix(np.asarray(xy, float)), seed=rig._q).q)
        least = math.inf
        for coords in tool_poses:
            pose(tool.arm, tool._initial_q(np.asarray(coords, float)))
            found = p.getClosestPoints(tool.arm.body, rig.arm.body, 0.25, physicsClientId=c)
            least = min(least, min((float(x[8]) for x in found), default=0.25))
        return least
    finally:
        for arm in (tool.arm, rig.arm):
            state = saved[id(arm)]
            pose(arm, [q for q, _ in state], [v for _, v in state])


def check_views_clear(scene: "SurgicalScene", uses) -> dict[str, float]:
    """Refuse a view preset at which the WAM's wrist would come within :data:`ARM_CLEARANCE_M` of
    the UR3 (``ConfigurationError``, before anything moves).  ``uses`` lists
    ``(label, preset, instrument_inside)``: a view shown while an instrument is inside is checked
    against the instrument's whole work envelope, one shown while it is out against the retracted
    pose.  Returns the clearance [mm] of each use."""
    port = scene.tool.port()
    retracted = [np.array([port.ready[0], port.ready[1], port.retracted_depth, 0.0])]
    inside = _work_envelope(scene)
    out = {}
    for label, preset, instrument_inside in uses:
        xy = scene.camera.view_presets()[preset].xy
        d = arm_clearance(scene, xy, inside if instrument_inside else retracted)
        if d < ARM_CLEARANCE_M:
            raise ConfigurationError(
                f"{label}: the view preset {preset!r} (magnet at {tuple(round(float(v), 3) for v in xy)}) brings the "
                f"WAM {abs(d) * 1000:.0f} mm {'into' if d < 0 else 'near'} the UR3 "
                f"{'working inside' if instrument_inside else 'with its instrument out'}; the arms must stay "
                f"{ARM_CLEARANCE_M * 1000:.0f} mm apart (move the preset away from the robot's trocar)")
        out[label] = round(d * 1000.0, 1)
    return out


def protocol_view_uses(protocol) -> list[tuple[str, str, bool]]:
    """``(label, preset, instrument_inside)`` of every ``EndoscopeView`` of ``protocol``: an instrument
    counts as inside during a stage it is inside at any time of (inserted before or during it)."""
    uses, inside = [], False
    for stage in protocol.stages:
        during = inside
        for action in stage.tool_actions:
            if action.node == "InsertInstrument":
                inside = during = True
            elif action.node == "RetractInstrument":
                inside = False
        for action in stage.camera_actions:
            if action.node == "EndoscopeView":
                uses.append((f"stage {stage.number}", str(action.ports["preset"]), during))
    return uses


def _no_arm_collisions(world, a: int, b: int) -> None:
    """The two arms pass through each other in the physics (their overlaps are counted instead,
    :meth:`SurgicalScene.before_tick`): nothing plans them apart yet, and a collision would knock
    the instrument off its trocar."""
    import pybullet as p

    c = world.client
    for i in range(-1, p.getNumJoints(a, physicsClientId=c)):
        for j in range(-1, p.getNumJoints(b, physicsClientId=c)):
            p.setCollisionFilterPair(a, b, i, j, 0, physicsClientId=c)


def _node(tag: str, name: str | None = None, **ports):
    from behaviours.registry import REGISTRY

    return REGISTRY.create(tag, name=name or tag, **ports)


def smoke_tree(camera: bool = True) -> py_trees.behaviour.Behaviour:
    """The six stages' tool actions as one hand-written sequence (see the module docstring)."""
    seq = py_trees.composites.Sequence

    def stage(number: int, children) -> py_trees.behaviour.Behaviour:
        return seq(name=f"Stage{number}", memory=True, children=list(children))

    view = (lambda preset: [_node("EndoscopeView", f"View_{preset}", preset=preset)]) if camera else (lambda p: [])
    clips = [_node("Clip", f"Clip_{v}_{i}", vessel=v, position=side)
             for v in VESSEL_ORDER for i, side in enumerate(("patient", "patient", "specimen"))]
    cuts = [_node("Cut", f"Cut_{v}", vessel=v) for v in VESSEL_ORDER]
    stages = [
        stage(1, view("hilum") or [py_trees.behaviours.Success(name="NoCamera")]),
        stage(2, [_node("InsertInstrument", "InsertForceps", instrument="forceps"),
                  _node("GraspTissue", "GraspKidney", target="kidney"), _node("RetractTissue")]),
        stage(3, view("hilum") or [py_trees.behaviours.Success(name="NoCamera")]),
        stage(4, [_node("InsertInstrument", "InsertClipApplier", instrument="clip_applier"), *clips]),
        stage(5, [_node("InsertInstrument", "InsertScissors", instrument="scissors"), *cuts]),
        stage(6, [_node("RetractInstrument"), *view("overview")]),
    ]
    return seq(name="KidneyResectionTool", memory=True, children=stages)


class KidneyResectionSmoke(Scenario):
    """The smoke run (see the module docstring) on :func:`surgical_scene`, judged from the tissue."""

    tick_period = 1.0 / TICK_HZ

    def __init__(self, seed: int = 0, camera: bool = True, faults: Sequence[ToolFault] = (),
                 max_sim_s: float = 400.0):
        self.seed, self.camera, self.faults, self.max_sim_s = int(seed), bool(camera), list(faults), float(max_sim_s)
        self.root = None
        self._cpu0 = 0.0

    def build(self):
        return surgical_scene(self.seed, camera=self.camera, faults=self.faults)

    def bind(self, scene: SurgicalScene):
        self.root = smoke_tree(self.camera)
        # the smoke run's views: the hilum with the instrument out (stage 1) and in (stage 3), the overview
        self.view_clearance_mm = check_views_clear(scene, [("stage 1", "hilum", False), ("stage 3", "hilum", True),
                                                           ("stage 6", "overview", False)]) if self.camera else {}
        self._cpu0 = time.process_time()
        return scene.bind(self.root)

    def deadline(self, scene: SurgicalScene) -> float:
        return scene.world.time + self.max_sim_s

    def before_tick(self, scene: SurgicalScene) -> None:
        scene.before_tick()

    def halt(self, scene: SurgicalScene) -> None:
        if self.root is not None and self.root.status == py_trees.common.Status.RUNNING:
            self.root.stop(py_trees.common.Status.INVALID)

    def judge(self, scene: SurgicalScene, episode: Episode) -> dict:
        out = scene.report()
        failure = ""
        if episode.status == py_trees.common.Status.FAILURE:
            failed = [n for n in self.root.iterate() if n.status == py_trees.common.Status.FAILURE
                      and not n.children]
            failure = failed[0].feedback_message if failed else "the tree failed"
        elif episode.timed_out:
            failure = f"not done within {self.max_sim_s:g} s"
        done_cutting = all(scene.field.cuts[v] for v in VESSEL_ORDER)
        if not failure and (out["unsafe_cuts"] or out["cut_rule_breaches"]):
            failure = "a vessel was cut without its clips"
        stages = sum(1 for s in self.root.children if s.status == py_trees.common.Status.SUCCESS)
        out.update({
            "scenario": "kidney-resection-smoke",
            "seed": self.seed,
            "success": not failure and done_cutting,
            "failure_reason": failure or None,
            "stages_completed": stages,
            "sim_time_s": round(episode.sim_time_s, 3),
            "wall_time_s": round(episode.wall_time_s, 3),
            "real_time_factor": round(episode.sim_time_s / episode.tick_wall_s, 2) if episode.tick_wall_s > 0 else None,
            "cpu_s_per_sim_s": round(episode.cpu_time_s / episode.sim_time_s, 4) if episode.sim_time_s > 0 else None,
            "ik_fallbacks": scene.tool.ik_fallbacks,
            "view_clearance_mm": self.view_clearance_mm,
        })
        return out

    def write_artefacts(self, scene: SurgicalScene, result: dict, out: Path) -> list[str]:
        from common.files import write_json

        path = out / "result.json"
        write_json(path, result)
        return [str(path)]


# -- the whole procedure: the protocol driven by the surgeon's glove ---------------------------------
#: Simulated seconds after which a procedure counts as not completed (as ``bench kidney-protocol``).
PROCEDURE_TIMEOUT_S = 900.0
#: Training repetitions per gesture of the surgeon's own earlier session (as the paper).
TRAINING_REPETITIONS = 30


class KidneyResection(Scenario):
    """The whole kidney resection (seed 000 §2.5): surgeon ``surgeon``'s glove moves the shipped
    protocol from stage to stage, and each stage's actions run on both arms of :func:`surgical_scene`.

    Surgeon ``n`` is trained on their own earlier session (:func:`planners.surgeon.trained_surgeon`,
    ``repetitions`` per gesture); the procedure is a later session, seeded by ``seed``
    (:func:`planners.surgeon.prepare_procedure`).  The glove stream is played in step with the
    world's clock: the protocol's ``Perceive`` reads it up to the world time at every tick, and
    the tool arm's insertions reach it through the blackboard (``/tool/inserted``).  Both arms'
    stops are the working memory's halt callbacks, so an emergency stop (``emergency_stop_at``,
    seconds into the procedure) or a failed action halts them both.

    ``stages`` runs only the protocol's first ``stages`` stages (a shortened procedure, for tests);
    ``trained`` may hand in ``(surgeon, library, segmenter)`` already trained (a benchmark trains once
    per surgeon).  The surgeon's own hand and tool move as ``endoscope-follow``'s scripted surgeon of
    ``seed``; the hand's fingers take the posture of the glove sample being played (the glove's own
    hand model with the surgeon's morphology, :mod:`scenes.worlds.glove_hand`); ``in_view_share`` is the share of camera
    frames, taken while an ``EndoscopeFollow`` runs, in which its target is truly in view.
    """

    tick_period = 1.0 / TICK_HZ

    def __init__(self, surgeon: int, seed: int, *, protocol: str = "kidney_resection",
                 repetitions: int = TRAINING_REPETITIONS, stages: int | None = None,
                 max_sim_s: float = PROCEDURE_TIMEOUT_S, emergency_stop_at: float | None = None,
                 trained: tuple | None = None, keep_frames: bool = False) -> None:
        from dataclasses import replace

        from planners.protocol_file import load_protocol
        from planners.surgeon import check_surgeon

        self.surgeon_number = check_surgeon(surgeon)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigurationError(f"seed must be a non-negative integer, got {seed!r}")
        if isinstance(repetitions, bool) or not isinstance(repetitions, (int, np.integer)) or repetitions < 3:
            raise ConfigurationError(f"repetitions must be an integer of at least 3, got {repetitions!r}")
        if not (math.isfinite(max_sim_s) and max_sim_s > 0):
            raise ConfigurationError(f"the time limit must be a positive number of seconds, got {max_sim_s}")
        if emergency_stop_at is not None and not (math.isfinite(emergency_stop_at) and emergency_stop_at >= 0):
            raise ConfigurationError(f"the emergency stop must come at a finite time >= 0 s, got {emergency_stop_at}")
        self.semantic, protocol_ = load_protocol(protocol)
        if stages is not None:
            if isinstance(stages, bool) or not isinstance(stages, (int, np.integer)) or \
                    not 1 <= stages <= len(protocol_.stages):
                raise ConfigurationError(f"stages must be 1 to {len(protocol_.stages)}, got {stages!r}")
            protocol_ = replace(protocol_, stages=protocol_.stages[:int(stages)])
        self.protocol = protocol_
        self.seed, self.repetitions, self.max_sim_s = int(seed), int(repetitions), float(max_sim_s)
        self.emergency_stop_at = emergency_stop_at
        self.trained = trained
        self.keep_frames = bool(keep_frames)   # keep camera frames for the --out GIF
        self.frames = None
        self.drawing_backend: str | None = None  # how tree.png was drawn, once written
        self.overlap_by_stage: dict[str, int] = {}
        self.procedure = None
        self.root = None
        self.train_s = 0.0

    def build(self):
        if self.trained is None:
            from planners.surgeon import trained_surgeon

            tic = time.perf_counter()
            self.trained = trained_surgeon(self.surgeon_number, self.repetitions)
            self.train_s = time.perf_counter() - tic
        return surgical_scene(self.seed, camera=True, hand=self.trained[0].hand)

    def bind(self, scene: SurgicalScene):
        from behaviours.bt.clock import CallableClock
        from planners.surgeon import prepare_procedure
        from scenes.worlds.abdomen import MARKER_RGB

        world, t0 = scene.world, scene.start_time
        clock = CallableClock(lambda: world.time - t0)  # procedure time: 0 when the surgeon begins
        surgeon, library, segmenter = self.trained
        emergency = None if self.emergency_stop_at is None else float(self.emergency_stop_at)
        self.procedure = prepare_procedure(self.semantic, self.protocol, surgeon, library, segmenter, self.seed,
                                           clock, emergency_stop_at=emergency)
        wm = self.procedure.memory
        wm.halt_callbacks += [lambda: scene.tool.emergency_stop("the protocol halted the arms"),
                              lambda: scene.camera.emergency_stop("the protocol halted the arms")]
        self.root = self.procedure.root
        # the views the protocol asks for keep the WAM clear of the UR3 (refused otherwise)
        self.view_clearance_mm = check_views_clear(scene, protocol_view_uses(self.protocol))
        self._move_surgeon_and_score(scene)
        tree = py_trees.trees.BehaviourTree(self.root)
        tree.setup(memory=wm, clock=clock, arm=scene.camera, tool=scene.tool, markers=MARKER_RGB)
        return tree

    def _move_surgeon_and_score(self, scene: SurgicalScene) -> None:
        """The surgeon's own hand and tool move in the scene (:class:`scenes.worlds.surgeon.ScriptedSurgeon`
        of ``seed``, as in ``endoscope-follow``), placed before every camera frame, and the hand's
        fingers take the posture of the glove sample played last (the gesture you see is the
        gesture in the data); each frame taken while an ``EndoscopeFollow`` runs is scored: is its
        target truly in view (ground truth)."""
        from behaviours.endoscope import EndoscopeFollowBehaviour
        from scenes.worlds.surgeon import ScriptedSurgeon

        from scenes.worlds.abdomen import forearm_pose

        world, abdomen, rig, t0 = scene.world, scene.abdomen, scene.camera, scene.start_time
        hands = self.hands = ScriptedSurgeon(self.seed, self.max_sim_s + 1.0)
        glove, fingers = self.procedure.surgeon.glove, scene.glove_hand
        rest = np.deg2rad(glove.surgeon.rest)  # before the first sample: the surgeon's resting hand
        self.postures_shown = 0
        followers = [n for n in self.root.iterate() if isinstance(n, EndoscopeFollowBehaviour)]
        self.in_view: list[bool] = []
        #: per scored frame: (procedure time, target, stage, tool change, the UR3's tip or None)
        self.scored: list[tuple] = []
        tool = scene.tool

        def place(_w=None) -> None:
            t = max(world.time - t0, 0.0)
            palm = hands.hand(t)
            abdomen.place_surgeon(palm, hands.tool_tip(t))
            if fingers is not None:
                posture = glove.posture
                fingers.place(forearm_pose(palm)[0], rest if posture is None else posture)
                self.postures_shown += posture is not None

        def score(frame) -> None:
            running = [f for f in followers if f.status == py_trees.common.Status.RUNNING]
            if not running:
                return
            skill = getattr(running[0], "skill", None)
            target = getattr(skill, "target", None)
            if target is None:
                return
            t = max(world.time - t0, 0.0)
            gt = abdomen.target_point(target, hands.hand(t), hands.tool_tip(t))
            u, v, z = rig.camera.project(gt)
            k = frame.intrinsics
            visible = z > 0 and 0 <= u < k.width and 0 <= v < k.height and \
                abdomen.target_seen(target, z, float(frame.depth[int(v), int(u)]))
            self.in_view.append(bool(visible))
            # what the attribution after the episode needs (scenes.worlds.occlusion): cheap reads only
            inside = tool.inside
            self.scored.append((t, target, str(self.procedure.memory.stage), not inside,
                                tool.tip_position() if inside else None))

        place()
        rig.camera.before_render.append(place)
        rig.camera.on_frame.append(score)
        if self.keep_frames:
            from scenes.scenarios.kidney_artefacts import FrameKeeper

            self.frames = FrameKeeper(lambda: max(world.time - t0, 0.0), lambda: self.procedure.memory.stage)
            rig.camera.on_frame.append(self.frames)

    def deadline(self, scene: SurgicalScene) -> float:
        return scene.start_time + self.max_sim_s

    def before_tick(self, scene: SurgicalScene) -> None:
        before = scene.arm_overlap_ticks
        scene.before_tick()
        if scene.arm_overlap_ticks > before and self.procedure is not None:  # which stage the arms overlap in
            stage = str(self.procedure.memory.stage)
            self.overlap_by_stage[stage] = self.overlap_by_stage.get(stage, 0) + 1

    def halt(self, scene: SurgicalScene) -> None:
        if self.root is not None and self.root.status == py_trees.common.Status.RUNNING:
            self.root.stop(py_trees.common.Status.INVALID)
        if self.procedure is not None:
            self.procedure.memory.finish()

    def judge(self, scene: SurgicalScene, episode: Episode) -> dict:
        from planners.surgeon import score_procedure

        tool = scene.report()
        score = score_procedure(self.procedure)
        n_stages = len(self.protocol.stages)
        failure = score["failure_reason"] or ""
        if not failure and episode.timed_out:
            failure = f"the procedure did not end within {self.max_sim_s:g} s"
        if not failure and episode.status == py_trees.common.Status.FAILURE:
            failure = "the protocol tree failed"
        if not failure and tool["tool_fault"]:
            failure = str(tool["tool_fault"])
        if not failure and (tool["unsafe_cuts"] or tool["cut_rule_breaches"]):
            failure = "a vessel was cut without its clips"
        if not failure and score["wrong_actions"]:
            failure = f"the robot acted on {score['wrong_actions']} misrecognised gesture(s)"
        if not failure and score["stage"] < n_stages:
            failure = f"the procedure stopped in stage {score['stage']} of {n_stages}"
        cuts_needed = n_stages == 6  # only the full procedure must end with the three vessels cut
        if not failure and cuts_needed and not all(scene.field.cuts[v] for v in VESSEL_ORDER):
            failure = "the procedure ended without every vessel cut"
        sim = episode.sim_time_s
        where = self._where_out_of_view(scene)  # after the timed episode: not in the CPU figure
        return {
            "scenario": "kidney-resection",
            "surgeon": self.surgeon_number,
            "seed": self.seed,
            "protocol": self.protocol.name,
            "success": not failure,
            "stages_completed": score["stages_completed"],
            "stages": n_stages,
            "stage_log": score["stage_log"],
            "gestures_true": score["gestures_true"],
            "gestures_recognised": score["gestures_recognised"],
            "bad_results": score["bad_results"],
            "corrections": score["corrections"],
            "wrong_actions": score["wrong_actions"],
            "records": score["records"],
            "records_unanswered": score["records_unanswered"],
            "records_of_gestures": score["records_of_gestures"],
            "records_recognised_right": score["records_recognised_right"],
            "records_of_unintended": score["records_of_unintended"],
            "wrong_gestures_made": score["wrong_gestures_made"],
            "unintended_movements": score["unintended_movements"],
            "recognition_latency_s": [round(x, 4) for x in score["recognition_latency_s"]],
            "stage_latency_s": [round(x, 4) for x in score["stage_latency_s"]],
            "messages": score["messages"],
            "clips": tool["clips"],
            "clips_fired": tool["clips_fired"],
            "cuts": tool["cuts"],
            "unsafe_cuts": tool["unsafe_cuts"],
            "rcm_error_max_mm": tool["rcm_error_max_mm"],
            "rcm_error_p99_mm": tool["rcm_error_p99_mm"],
            "unintended_contacts": tool["unintended_contacts"],
            "in_view_share": round(float(np.mean(self.in_view)), 4) if self.in_view else None,
            "in_view_frames": len(self.in_view),
            **where,
            "arm_overlap_ticks": tool["arm_overlap_ticks"],
            "arm_overlap_ticks_by_stage": dict(sorted(self.overlap_by_stage.items())),
            "arm_overlap_links": tool["arm_overlap_links"],
            "arm_overlap_magnet_box": tool["arm_overlap_magnet_box"],
            "view_clearance_mm": self.view_clearance_mm,
            "fingers_from_glove_frames": self.postures_shown,
            "emergency_stop_at": score["emergency_stop_at"],
            "sim_time_s": round(sim, 3),
            "wall_time_s": round(episode.wall_time_s, 3),
            "train_s": round(self.train_s, 3),
            "real_time_factor": round(sim / episode.tick_wall_s, 2) if episode.tick_wall_s > 0 else None,
            # by this process's CPU time: less sensitive than the wall clock to a shared machine
            "cpu_time_s": round(episode.cpu_time_s, 3),
            "real_time_factor_cpu": round(sim / episode.cpu_time_s, 2) if episode.cpu_time_s > 0 else None,
            "failure_reason": failure or None,
        }

    def _where_out_of_view(self, scene: SurgicalScene) -> dict:
        """Where the in-view share goes, frame by scored frame (see :func:`attribute_in_view`)."""
        from scenes.worlds.abdomen import WALL_Z

        hands = self.hands
        trocar = tuple(float(c) for c in scene.tool.trocar)
        frames = [(hands.hand(t), hands.tool_tip(t), target, stage, change, tip)
                  for t, target, stage, change, tip in self.scored]
        return attribute_in_view(frames, self.in_view, trocar, wall_z=WALL_Z)

    def write_artefacts(self, scene: SurgicalScene, result: dict, out: Path) -> list[str]:
        """result.json, program.xml, endoscope.gif, outside.png, timeline.png and tree.png
        (:mod:`scenes.scenarios.kidney_artefacts`)."""
        from common.files import atomic_write, write_json
        from planners.draw import draw_tree
        from planners.xml_io import to_xml
        from scenes.scenarios import kidney_artefacts as pictures

        paths = [str(write_json(out / "result.json", result))]
        xml = out / "program.xml"
        atomic_write(xml, to_xml(self.root))
        paths.append(str(xml))
        gif = pictures.write_gif(self.frames.frames if self.frames is not None else [], out / "endoscope.gif")
        if gif is not None:
            paths.append(str(gif))
        paths.append(str(pictures.write_png(pictures.outside_view(scene.world, scene.abdomen.bodies.get("side_ym")), out / "outside.png")))
        truth = self.procedure.surgeon.glove.truth if self.procedure is not None else []
        paths.append(str(pictures.write_timeline(result, truth, self.semantic.ci_threshold, out / "timeline.png")))
        self.drawing_backend = draw_tree(self.root, out / "tree.png")
        paths.append(f"{out / 'tree.png'} ({self.drawing_backend})")
        return paths


def attribute_in_view(frames, in_view, robot_port, wall_z: float) -> dict:
    """Where the in-view share goes: per scored frame ``(palm, surgeon's tool tip, target, stage,
    tool change, the UR3's tip or None)`` and whether it was in view, can *any* lens position on the
    wall see the target (:meth:`scenes.worlds.occlusion.HandOcclusion.target_visible`: the surgeon's
    hand, forearm and instrument, the UR3's instrument and the organs hide it)?

    Returns ``visible_somewhere_share`` (the frames it could be seen in), ``in_view_share_where_visible``
    (the in-view share over those), ``target_outside_cavity_frames`` (the target above the wall's inner
    face: no camera inside could show it), ``tool_change_frames`` with their own
    ``in_view_share_tool_change`` (the UR3's instrument out of the cavity, retracted for an exchange:
    counted apart) and ``out_of_view_by_stage``: per stage the scored frames, those out of view, and of
    those the ones hidden from everywhere and the ones during a tool change."""
    from scenes.scenarios.endoscope_follow import MAGNET_REGION
    from scenes.sim.magnetic_camera import COUPLING
    from scenes.worlds.abdomen import AbdomenWorld
    from scenes.worlds.occlusion import HandOcclusion

    if len(frames) != len(in_view):
        raise ConfigurationError(f"{len(frames)} frames to attribute but {len(in_view)} in-view answers")
    visible = np.ones(len(frames), dtype=bool)
    outside = np.zeros(len(frames), dtype=bool)
    change = np.array([f[4] for f in frames], dtype=bool)
    lens_z = wall_z - COUPLING.camera_size[2]
    # the scorer's own tolerance: in view when the depth there is no nearer than the target's
    # surface less 1 cm (KidneyResection's score)
    tolerance = {t: AbdomenWorld.line_tolerance(t) for t in ("tool", "hand")}
    for target in sorted({f[2] for f in frames}):
        with HandOcclusion(MAGNET_REGION, lens_z, organs=True, target=target, robot_instrument=True) as sight:
            for i, (palm, tip, tgt, _, _, robot_tip) in enumerate(frames):
                if tgt != target:
                    continue
                outside[i] = AbdomenWorld.target_point(tgt, palm, tip)[2] >= wall_z
                visible[i] = not outside[i] and sight.target_visible(palm, tip, robot_tip, robot_port,
                                                                     tolerance=tolerance[tgt])
    seen = np.asarray(in_view, dtype=bool)
    # a frame the camera had the target in was seen from somewhere, whatever the line model says
    # (it draws the organs as capsules, the instrument by its drawn length): counted, then set
    overruled = int((seen & ~visible).sum())
    visible |= seen
    by_stage: dict[str, dict] = {}
    for i, f in enumerate(frames):
        row = by_stage.setdefault(f[3], {"frames": 0, "out_of_view": 0, "hidden_everywhere": 0, "tool_change": 0})
        row["frames"] += 1
        if not seen[i]:
            row["out_of_view"] += 1
            row["hidden_everywhere"] += int(not visible[i])
            row["tool_change"] += int(change[i])
    reachable = seen[visible]
    return {
        "visible_somewhere_share": round(float(visible.mean()), 4) if len(visible) else None,
        "in_view_share_where_visible": round(float(reachable.mean()), 4) if len(reachable) else None,
        "hidden_everywhere_frames": int((~visible).sum()),
        "in_view_though_lines_hidden_frames": overruled,
        "target_outside_cavity_frames": int(outside.sum()),
        "tool_change_frames": int(change.sum()),
        "in_view_share_tool_change": round(float(seen[change].mean()), 4) if change.any() else None,
        "out_of_view_by_stage": dict(sorted(by_stage.items())),
    }
