"""The endoscope-follow scenario: a scripted surgeon works in the abdomen while the WAM's magnet
moves the mini-camera to keep the instrument tip (or the surgeon's hand) centred.

Scene (seed 000 §2.5): the abdominal simulator (:mod:`scenes.worlds.abdomen`), the WAM with the
external magnet (:mod:`scenes.sim.magnet_rig`), the magnetically anchored camera
(:mod:`scenes.sim.magnetic_camera`), and the seeded scripted surgeon
(:mod:`scenes.worlds.surgeon`).  The behaviour tree is ``Sequence[EndoscopeView(start view),
EndoscopeFollow(target)]``, ticked at :data:`TICK_HZ`.

Scoring uses the ground truth the follower never sees: at every rendered frame the true target
point is projected into the true camera pose; it is *in view* when it projects inside the image
in front of the lens and the rendered depth there is not nearer than its surface (not occluded).
The centring error is its distance from the image centre over the half-diagonal.  The camera
*moves* in a frame when its body travelled more than :data:`MOVING_THRESHOLD` since the last one.
Jerk: every commanded magnet sample and every commanded WAM joint sample (one per physics step)
is differentiated three times and compared with the limits — the magnet's jerk vector against
its Cartesian limit, each joint's against its own limit; ``camera_jerk_peak_over_limit`` is the
largest ratio (≤ 1 means within the limits at every step).  ``joint_jerk_norm_peak_over_limit``
also reports the seven joints' jerk vector's magnitude over the per-joint limit (stricter than
the limits themselves).

Modes: ``follow`` (the skill), and the benchmark's baselines ``fixed`` (the camera stays at the
start view) and ``no-dead-zone`` (the same follower re-centring at any error).

:class:`EndoscopeFollowScenario` is the scenario for :func:`scenes.runner.run_scenario` (the
runner owns the tick loop, the recording, the halt and the timing); :func:`run` runs it.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import py_trees

from scenes.runner import Episode, Scenario
from skills.errors import ConfigurationError

__all__ = ["TICK_HZ", "PHYSICS_HZ", "FRAME_HZ", "MODES", "check_request", "run", "RunResult",
           "EndoscopeFollowScenario", "EndoscopeScene"]

#: Behaviour-tree ticks per second of simulation; physics steps per second; camera frames per second.
TICK_HZ = 30.0
PHYSICS_HZ = 120.0
FRAME_HZ = 10.0
#: The camera counts as moving in a frame when it travelled more than this since the last [m].
MOVING_THRESHOLD = 0.001
#: Limits of the command's inputs.
MAX_DURATION_S = 600.0
MIN_DURATION_S = 1.0
MAX_SEED = 1_000_000
MODES = ("follow", "fixed", "no-dead-zone")
#: Where the magnet may go on the wall: the cavity less a margin [m].
MAGNET_REGION = ((-0.20, 0.20), (-0.15, 0.15))


def check_request(seed, target: str, duration_s, start_view: str, mode: str = "follow") -> None:
    """Refuse bad input before anything is built (one clear :class:`ConfigurationError`)."""
    from scenes.worlds.abdomen import VIEW_PRESETS
    from skills.endoscope import TARGETS

    if target not in TARGETS:
        raise ConfigurationError(f"unknown --target {target!r}: choose one of {', '.join(TARGETS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise ConfigurationError(f"--seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) or not math.isfinite(duration_s) \
            or not MIN_DURATION_S <= duration_s <= MAX_DURATION_S:
        raise ConfigurationError(f"--duration must lie in [{MIN_DURATION_S:g}, {MAX_DURATION_S:g}] s, got {duration_s!r}")
    if not isinstance(start_view, str) or start_view not in VIEW_PRESETS:
        raise ConfigurationError(f"unknown --view {start_view!r}: choose one of {', '.join(VIEW_PRESETS)}")
    if mode not in MODES:
        raise ConfigurationError(f"unknown mode {mode!r}: choose one of {', '.join(MODES)}")


@dataclass
class RunResult:
    """Everything a run measured (``summary()`` is the command's JSON)."""

    summary: dict
    frames: list = field(default_factory=list)  # (rgb, detection or None) for the GIF
    outside_rgb: np.ndarray | None = None
    tree_text: str = ""
    tree_xml: str = ""


def _jerk_ratio(times, samples, limit) -> float:
    """Peak third difference over its limit: a scalar limit bounds the jerk vector's magnitude
    (the magnet's Cartesian limit), a vector one each component (joint limits are per joint)."""
    if len(samples) < 5:
        return 0.0
    x = np.asarray(samples, dtype=float)
    dt = float(np.median(np.diff(times)))
    jerk = np.diff(x, n=3, axis=0) / dt ** 3
    if np.ndim(limit) == 0:
        return float(np.max(np.linalg.norm(jerk, axis=1)) / limit)
    return float(np.max(np.abs(jerk) / np.asarray(limit)))


@dataclass
class EndoscopeScene:
    """What :class:`EndoscopeFollowScenario` builds: the world, the abdomen, the WAM's camera rig,
    the scripted surgeon and the ground-truth score kept at every rendered frame."""

    world: object
    abdomen: object
    rig: object
    surgeon: object
    t_offset: float = 0.0
    score: dict = field(default_factory=lambda: {"in_view": [], "error": [], "moving": [], "wide": [],
                                                 "occluded": [], "truth": {}, "surgeon_t": []})
    frames: list = field(default_factory=list)  # (rgb, frame time) kept for the GIF


class EndoscopeFollowScenario(Scenario[EndoscopeScene, RunResult]):
    """The scenario (module docstring) for :func:`scenes.runner.run_scenario`: it records, halts and
    times as every other scenario; its result is a :class:`RunResult`.

    The tree is ticked at :data:`TICK_HZ` until ``duration_s`` of simulation after the camera
    settled (the deadline: the follower is then preempted and brakes the magnet), or until it
    fails.  Bad input raises :class:`~skills.errors.ConfigurationError` before anything is built.
    """

    tick_period = 1.0 / TICK_HZ

    def __init__(self, seed: int, target: str = "tool", duration_s: float = 30.0, start_view: str = "overview",
                 mode: str = "follow", keep_frames: bool = False):
        check_request(seed, target, duration_s, start_view, mode)
        self.seed, self.target, self.duration_s = int(seed), target, float(duration_s)
        self.start_view, self.mode, self.keep_frames = start_view, mode, bool(keep_frames)
        self.root = None
        self.follow = None
        self._skill = None  # the follower's skill, kept past its preemption (terminate lets it go)

    @contextmanager
    def build(self) -> Iterator[EndoscopeScene]:
        import behaviours.endoscope  # noqa: F401  (imported here, not in bind: the episode times the loop)
        from scenes.sim.magnet_rig import WamMagnetRig
        from scenes.sim.world import World
        from scenes.worlds.abdomen import VIEW_PRESETS, WALL_THICKNESS, WALL_Z, build_abdomen
        from scenes.worlds.surgeon import ScriptedSurgeon
        from skills.endoscope import FollowSettings, ViewPreset, centring_error

        presets = {k: ViewPreset(tuple(v["xy"]), float(v["fov_deg"])) for k, v in VIEW_PRESETS.items()}
        surgeon = ScriptedSurgeon(self.seed, self.duration_s)
        py_trees.blackboard.Blackboard.clear()
        world = World(timestep=1.0 / PHYSICS_HZ)
        try:
            abdomen = build_abdomen(world)
            start = presets[self.start_view]
            rig = WamMagnetRig(world, WALL_Z, WALL_THICKNESS, start.xy, MAGNET_REGION, presets,
                               fov_deg=start.fov_deg, rate_hz=FRAME_HZ, seed=self.seed)
            scene = EndoscopeScene(world, abdomen, rig, surgeon)
            target = self.target

            def move_surgeon(w) -> None:
                # the hand and the tool collide with nothing: only the camera's picture needs them, so
                # they are placed just before each frame, at the very time the frame is scored
                t = max(w.time - scene.t_offset, 0.0)
                abdomen.place_surgeon(surgeon.hand(t), surgeon.tool_tip(t))

            rig.camera.before_render.append(move_surgeon)
            abdomen.place_surgeon(surgeon.hand(0.0), surgeon.tool_tip(0.0))
            world.run_for(0.5)  # the camera settles on the wall under the magnet

            # -- scoring at every rendered frame (ground truth, never seen by the follower)
            score = scene.score
            last_cam = [rig.camera.pose()[:3, 3].copy()]
            working_fov = FollowSettings().fov_deg

            def on_frame(frame) -> None:
                if world.time < scene.t_offset:
                    return
                t = max(world.time - scene.t_offset, 0.0)  # where move_surgeon put it for this frame
                gt = abdomen.target_point(target, surgeon.hand(t), surgeon.tool_tip(t))
                u, v, z = rig.camera.project(gt)
                k = frame.intrinsics
                inside = z > 0 and 0 <= u < k.width and 0 <= v < k.height
                visible = False
                if inside:
                    visible = abdomen.target_seen(target, z, float(frame.depth[int(v), int(u)]))
                score["in_view"].append(bool(visible))
                score["surgeon_t"].append(t)
                score["occluded"].append(bool(inside and not visible))
                score["error"].append(centring_error(u, v, k) if z > 0 else math.inf)
                cam = rig.camera.pose()[:3, 3]
                score["moving"].append(bool(np.linalg.norm(cam - last_cam[0]) > MOVING_THRESHOLD))
                last_cam[0] = cam.copy()
                score["truth"][round(frame.timestamp, 6)] = (u, v, visible)
                score["wide"].append(rig.field_of_view() > working_fov + 1e-6)
                if self.keep_frames and len(scene.frames) < 1200:
                    scene.frames.append((frame.rgb, round(frame.timestamp, 6)))

            rig.camera.on_frame.append(on_frame)
            scene.t_offset = world.time
            yield scene
        finally:
            world.close()

    def bind(self, scene: EndoscopeScene) -> py_trees.trees.BehaviourTree:
        """``Sequence[EndoscopeView(start view), EndoscopeFollow(target)]``; the fixed camera's
        baseline holds the start view instead of following."""
        from behaviours.endoscope import EndoscopeFollowBehaviour, EndoscopeViewBehaviour
        from scenes.worlds.abdomen import MARKER_RGB

        const = f"/{py_trees.ports.CONST_PREFIX}"
        dead_zone = 0.0 if self.mode == "no-dead-zone" else 0.10
        show = EndoscopeViewBehaviour(name="ShowStartView")
        show.setup_ports(port_remappings={"preset": f"{const}{self.start_view}"})
        children = [show]
        if self.mode == "fixed":
            children.append(py_trees.behaviours.Running(name="HoldStartView"))
        else:
            self.follow = EndoscopeFollowBehaviour(name="FollowTarget")
            self.follow.setup_ports(port_remappings={
                "target": f"{const}{self.target}",
                "dead_zone": f"{const}{str(dead_zone).replace('.', py_trees.ports.DOT_REPLACEMENT)}",
                "detection": "/endoscope/target"})
            children.append(self.follow)
        self.root = py_trees.composites.Sequence(name="Endoscope", memory=True, children=children)
        tree = py_trees.trees.BehaviourTree(self.root)
        tree.setup(arm=scene.rig, markers=MARKER_RGB)
        return tree

    def before_tick(self, scene: EndoscopeScene) -> None:
        # the judge scores the follower's detections after the deadline, when the preempted
        # behaviour has let its skill go: keep a hold of it
        if self.follow is not None and self.follow.skill is not None:
            self._skill = self.follow.skill

    def deadline(self, scene: EndoscopeScene) -> float:
        return scene.t_offset + self.duration_s

    def halt(self, scene: EndoscopeScene) -> None:
        # preempt whatever still runs: the follower brings the magnet to rest
        if self.root is not None and self.root.status == py_trees.common.Status.RUNNING:
            self.root.stop(py_trees.common.Status.INVALID)

    def judge(self, scene: EndoscopeScene, episode: Episode) -> RunResult:
        from planners.draw import ascii_tree
        from scenes.robots.wam import WAM_MAX_JERK, wam_limits

        rig, score, root = scene.rig, scene.score, self.root
        result = RunResult(summary={})
        failure = ""
        if episode.status == py_trees.common.Status.FAILURE:
            leaf = root.tip() or root
            failure = next((c.feedback_message for c in root.iterate() if c.status == py_trees.common.Status.FAILURE
                            and c is not root), "") or leaf.feedback_message
        # the follower's detections (made at the tick after each frame), matched to the truth
        detections = {}
        if self._skill is not None:
            detections = {round(t, 6): d for t, d in self._skill.detections}
        det_error_px = [math.hypot(d.u - score["truth"][t][0], d.v - score["truth"][t][1])
                        for t, d in detections.items() if d is not None and t in score["truth"] and score["truth"][t][2]]
        detected = [detections.get(t) is not None for t in score["truth"]]
        result.frames = [(rgb, detections.get(t)) for rgb, t in scene.frames]
        sim_time = scene.world.time - scene.t_offset
        log_t = np.array([t for t, _, _ in rig.log])
        magnet_ratio = _jerk_ratio(log_t, [xy for _, xy, _ in rig.log], rig.limits().max_jerk)
        joints = [q for _, _, q in rig.log]
        joint_ratio = _jerk_ratio(log_t, joints, wam_limits().max_jerk)  # each joint against its limit
        joint_norm_ratio = _jerk_ratio(log_t, joints, WAM_MAX_JERK)  # the 7-vector's magnitude (stricter)
        errors = np.array(score["error"], dtype=float)
        in_view = np.array(score["in_view"], dtype=bool)
        if self.keep_frames:
            result.outside_rgb = _outside_view(scene)
        result.tree_text = ascii_tree(root)
        try:
            from planners.xml_io import to_xml

            result.tree_xml = to_xml(root)
        except Exception as exc:  # the exporter's vocabulary may not know these nodes yet
            result.tree_xml = f"<!-- not exportable: {exc} -->\n"
        finite = errors[np.isfinite(errors)]
        # the frames in which some camera position on the wall sees the target (after the timed
        # episode: line casting against the surgeon's hand, forearm and instrument, and the organs)
        visible_somewhere = _visible_somewhere(self.target, scene.surgeon, score["surgeon_t"])
        if len(visible_somewhere) == len(in_view):
            # a frame the camera had the target in was seen from somewhere, whatever the lines say
            # (the line model draws the organs as capsules)
            visible_somewhere = visible_somewhere | in_view
        reachable = in_view[visible_somewhere] if len(visible_somewhere) == len(in_view) else in_view[:0]
        lost = int(rig.camera.losses)
        if lost and not failure:
            failure = "camera lost"
        limits = rig.limits()
        result.summary = {
            "scenario": "endoscope-follow",
            "seed": self.seed,
            "target": self.target,
            "mode": self.mode,
            "start_view": self.start_view,
            "success": not failure and lost == 0,
            "failure_reason": failure or None,
            "in_view_share": round(float(in_view.mean()), 4) if len(in_view) else 0.0,
            # in_view_share over the frames in which the target could be seen at all (issue 11's
            # share counts the frames the hand hides the tip from every camera position too)
            "in_view_share_where_visible": round(float(reachable.mean()), 4) if len(reachable) else None,
            "visible_somewhere_share": round(float(np.mean(visible_somewhere)), 4) if len(visible_somewhere) else None,
            "centring_error_median": round(float(np.median(errors)), 4) if len(errors) and np.isfinite(np.median(errors)) else None,
            "centring_error_p95": round(float(np.percentile(finite, 95)), 4) if len(finite) else None,
            "camera_lost": lost,
            "camera_jerk_peak_over_limit": round(max(magnet_ratio, joint_ratio), 4),
            "magnet_jerk_peak_over_limit": round(magnet_ratio, 4),
            "joint_jerk_peak_over_limit": round(joint_ratio, 4),
            "joint_jerk_norm_peak_over_limit": round(joint_norm_ratio, 4),
            "camera_moving_share": round(float(np.mean(score["moving"])), 4) if score["moving"] else 0.0,
            "occluded_share": round(float(np.mean(score["occluded"])), 4) if score["occluded"] else 0.0,
            "wide_lens_share": round(float(np.mean(score["wide"])), 4) if score["wide"] else 0.0,
            "detection_rate": round(float(np.mean(detected)), 4) if detected else 0.0,
            "detector_error_px_median": round(float(np.median(det_error_px)), 2) if det_error_px else None,
            "frames": int(len(in_view)),
            "magnet_speed_limit_m_s": round(limits.max_speed, 4),
            "camera_loss_speed_m_s": round(limits.loss_speed, 4),
            "sim_time_s": round(float(sim_time), 3),
            "wall_time_s": round(episode.wall_time_s, 3),
            "real_time_factor": round(float(sim_time) / episode.tick_wall_s, 2) if episode.tick_wall_s > 0 else None,
            # CPU seconds of this process per simulated second: less sensitive than the wall
            # clock to other processes sharing the machine
            "cpu_s_per_sim_s": round(episode.cpu_time_s / float(sim_time), 4) if sim_time > 0 else None,
            "render_ms_per_frame": round(1000 * rig.camera.render_seconds / max(1, rig.camera.frames_rendered), 1),
        }
        return result

    def write_artefacts(self, scene: EndoscopeScene, result: RunResult, out: Path) -> list[str]:
        return write_outputs(result, out)


def run(seed: int, target: str = "tool", duration_s: float = 30.0, start_view: str = "overview",
        mode: str = "follow", keep_frames: bool = False, out: str | Path | None = None) -> RunResult:
    """Run the scenario through :func:`scenes.runner.run_scenario`; see the module docstring.

    With ``out`` (a folder) the run is recorded there (``RUN_LOG``, every tick on the simulated
    clock, docs/run-log.md) and its artefacts are written (:func:`write_outputs`); their paths
    are the summary's ``outputs``.  Bad input raises before anything is built.
    """
    from scenes.runner import run_scenario

    scenario = EndoscopeFollowScenario(seed, target, duration_s, start_view, mode,
                                       keep_frames=keep_frames or out is not None)
    done = run_scenario(scenario, out)
    result = done.result
    if out is not None:
        result.summary["outputs"] = done.artefacts
    return result


def _visible_somewhere(target: str, surgeon, times) -> np.ndarray:
    """Per scored frame (the surgeon's clock ``times``): can any lens position over the magnet's
    region see the target?  :class:`scenes.worlds.occlusion.HandOcclusion`, the line casting of
    ``bench endoscope-occlusion`` (organs included)."""
    from scenes.sim.magnetic_camera import COUPLING
    from scenes.worlds.abdomen import WALL_Z, AbdomenWorld
    from scenes.worlds.occlusion import HandOcclusion

    if not times:
        return np.zeros(0, dtype=bool)
    # each line ends the scorer's depth tolerance short of the target, as the scorer's own test
    tolerance = AbdomenWorld.line_tolerance(target)
    with HandOcclusion(MAGNET_REGION, WALL_Z - COUPLING.camera_size[2], organs=True, target=target) as sight:
        return np.array([sight.target_visible(surgeon.hand(t), surgeon.tool_tip(t), tolerance=tolerance)
                         for t in times], dtype=bool)


def _outside_view(scene: EndoscopeScene) -> np.ndarray:
    """A picture of the set-up from outside, through the open front of the simulator (its front
    wall moved out of the picture: :func:`scenes.worlds.abdomen.outside_view`)."""
    from scenes.worlds.abdomen import FRONT_WALL, outside_view

    return outside_view(scene.world, scene.abdomen.bodies.get(FRONT_WALL), eye=(-0.25, -0.95, 0.30),
                        target=(0.05, 0.0, 0.12), fov_deg=45)


def write_outputs(result: RunResult, out: Path) -> list[str]:
    """The endoscope GIF (detected target marked), the outside PNG, the tree (text and XML), result.json."""
    from PIL import Image, ImageDraw

    from common.files import atomic_output, atomic_write, write_json

    out.mkdir(parents=True, exist_ok=True)
    tiles = []
    for rgb, det in result.frames:
        img = Image.fromarray(rgb).resize((320, 240), Image.NEAREST)
        draw = ImageDraw.Draw(img)
        cx, cy = 160, 118
        draw.line([cx - 6, cy, cx + 6, cy], fill=(255, 255, 255))
        draw.line([cx, cy - 6, cx, cy + 6], fill=(255, 255, 255))
        if det is not None:
            u, v = 2 * det.u, 2 * det.v
            draw.ellipse([u - 9, v - 9, u + 9, v + 9], outline=(255, 255, 0), width=2)
        tiles.append(img)
    paths = []
    if tiles:
        gif = out / "endoscope.gif"
        with atomic_output(gif) as tmp:
            tiles[0].save(tmp, format="GIF", save_all=True, append_images=tiles[1:], duration=100, loop=0)
        paths.append(str(gif))
    if result.outside_rgb is not None:
        png = out / "outside.png"
        with atomic_output(png) as tmp:
            Image.fromarray(result.outside_rgb).save(tmp, format="PNG")
        paths.append(str(png))
    atomic_write(out / "tree.txt", result.tree_text + "\n")
    atomic_write(out / "program.xml", result.tree_xml)
    write_json(out / "result.json", result.summary)
    paths += [str(out / "tree.txt"), str(out / "program.xml"), str(out / "result.json")]
    return paths
