"""The magnetically anchored camera: attraction law, derived limits, lag behind a moving magnet,
loss when the magnet moves too fast or too far, and the detector against the ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenes.sim.magnetic_camera import COUPLING, MagneticCamera, attraction, coupling_limits
from scenes.sim.world import World
from scenes.worlds.abdomen import MARKER_RGB, WALL_THICKNESS, WALL_Z, build_abdomen
from skills.endoscope import SEARCH_WINDOW, detect_marker


class MovingMagnet:
    """A magnet face (axis down) that slides along +x at ``speed`` after ``start`` and may lift."""

    def __init__(self, world, speed=0.0, start=0.3, stop=math.inf, lift=0.0):
        self.world, self.speed, self.start, self.stop, self.lift = world, speed, start, stop, lift

    def x(self):
        t = min(max(self.world.time - self.start, 0.0), self.stop - self.start)
        return self.speed * t

    def __call__(self):
        m = np.eye(4)
        m[:3, :3] = np.diag([1.0, -1.0, -1.0])
        m[:3, 3] = (self.x(), 0.0, WALL_Z + WALL_THICKNESS + COUPLING.clearance + self.lift)
        return m


@pytest.fixture()
def scene():
    world = World(timestep=1.0 / 120.0)
    abdomen = build_abdomen(world)
    abdomen.place_surgeon((0.12, -0.05, 0.08), (-0.12, -0.05, 0.08))  # away from the camera's path
    yield world, abdomen
    world.close()


def _camera(world, magnet, rate_hz=0.5):
    return MagneticCamera(world, magnet, (0.0, 0.0), WALL_Z, WALL_THICKNESS, rate_hz=rate_hz)


def test_the_attraction_falls_with_distance_and_is_capped():
    d = np.linspace(0.005, 0.2, 50)
    f = attraction(d)
    assert np.all(np.diff(f) <= 0) and f.max() == COUPLING.force_cap
    assert attraction(2 * COUPLING.distance_ref) == pytest.approx(COUPLING.force_ref / 16)


def test_the_limits_follow_from_the_coupling():
    limits = coupling_limits(WALL_THICKNESS)
    assert limits.max_speed == pytest.approx(COUPLING.safety * limits.loss_speed)
    assert 0.0 < limits.detach_lag < 0.1
    assert limits.nominal_separation < limits.safe_separation < limits.lost_separation
    thicker = coupling_limits(WALL_THICKNESS + 0.01)
    assert thicker.loss_speed < limits.loss_speed  # a thicker wall holds the camera less firmly


def test_the_camera_hangs_under_the_magnet_and_lags_behind_it_when_it_moves(scene):
    world, _ = scene
    limits = coupling_limits(WALL_THICKNESS)
    magnet = MovingMagnet(world, speed=limits.max_speed, start=0.5, stop=1.5)
    cam = _camera(world, magnet)
    world.run_for(0.5)
    assert cam.separation() == pytest.approx(limits.nominal_separation, abs=1e-3)
    world.run_for(0.8)  # mid-move
    lag = magnet.x() - cam.pose()[0, 3]
    assert 0.003 < lag < limits.detach_lag  # behind the magnet, still held
    world.run_for(1.5)  # the magnet has stopped: the camera catches up (up to the static friction)
    assert magnet.x() - cam.pose()[0, 3] < lag
    assert not cam.lost and cam.losses == 0


def test_a_magnet_moving_faster_than_the_coupling_allows_loses_the_camera(scene):
    world, _ = scene
    limits = coupling_limits(WALL_THICKNESS)
    cam = _camera(world, MovingMagnet(world, speed=2.5 * limits.loss_speed, start=0.5))
    world.run_for(2.0)
    assert cam.lost and cam.losses == 1
    assert cam.pose()[2, 3] < WALL_Z - 0.02  # it fell off the wall


def test_a_magnet_lifted_too_far_from_the_wall_loses_the_camera(scene):
    world, _ = scene
    cam = _camera(world, MovingMagnet(world, lift=0.05))
    world.run_for(1.0)
    assert cam.lost


def test_the_detector_finds_the_tool_tip_and_the_glove_where_the_ground_truth_projects(scene):
    world, abdomen = scene
    cam = _camera(world, MovingMagnet(world))
    world.run_for(0.3)
    rng = np.random.default_rng(5)
    errors = {"tool": [], "hand": []}
    for _ in range(4):
        tool = np.array([rng.uniform(0.0, 0.05), rng.uniform(-0.03, 0.03), rng.uniform(0.05, 0.10)])
        hand = tool + np.array([-0.075, -0.035, 0.0])  # beside the tool, not over it
        abdomen.place_surgeon(hand, tool)
        frame = cam.render()
        for target, truth in (("tool", tool), ("hand", hand)):
            u, v, z = cam.project(abdomen.target_point(target, hand, tool))
            det = detect_marker(frame, MARKER_RGB[target])
            assert det is not None, f"{target} not found at {truth}"
            errors[target].append(math.hypot(det.u - u, det.v - v))
            assert det.depth == pytest.approx(z, abs=0.03)
    assert max(errors["tool"]) < 2.0  # pixels
    assert max(errors["hand"]) < 6.0  # pixels (3-5 px: the patch is 3 cm wide, partly shaded)
    abdomen.place_surgeon((0.2, 0.15, 0.05), (-0.2, 0.15, 0.05))  # both far outside the view
    frame = cam.render()
    assert detect_marker(frame, MARKER_RGB["tool"]) is None


def test_the_window_around_the_last_sighting_gives_the_whole_frames_answer(scene):
    world, abdomen = scene
    cam = _camera(world, MovingMagnet(world))
    world.run_for(0.3)
    rng = np.random.default_rng(8)
    for _ in range(3):
        tool = np.array([rng.uniform(0.0, 0.05), rng.uniform(-0.03, 0.03), rng.uniform(0.05, 0.10)])
        hand = tool + np.array([-0.075, -0.035, 0.0])
        abdomen.place_surgeon(hand, tool)
        frame = cam.render()
        for target in ("tool", "hand"):
            whole = detect_marker(frame, MARKER_RGB[target])
            assert whole is not None
            # near the last sighting, far from it (nothing in the window), and with the blob cut by
            # the window's edge: the same detection each time
            for near in ((whole.u + 9, whole.v - 7), (whole.u + 70, whole.v + 50),
                         (whole.u + SEARCH_WINDOW + 1, whole.v)):
                windowed = detect_marker(frame, MARKER_RGB[target], near=near)
                assert windowed == whole, (target, near)


def test_frames_come_at_the_fixed_rate(scene):
    world, _ = scene
    cam = _camera(world, MovingMagnet(world), rate_hz=10.0)
    world.run_for(1.0)
    assert cam.frames_rendered == 10
    assert cam.latest_frame().rgb.shape == (120, 160, 3)


def test_the_outside_view_looks_into_the_cavity_past_the_front_wall_and_puts_the_wall_back(scene):
    import pybullet as p

    from scenes.worlds.abdomen import FRONT_WALL, KIDNEY, outside_view

    world, abdomen = scene
    wall = abdomen.bodies[FRONT_WALL]
    before = p.getBasePositionAndOrientation(wall, physicsClientId=world.client)
    eye, target = (0.0, -0.9, 0.1), KIDNEY["centre"]  # level with the kidney, straight through the front wall
    seen = outside_view(world, wall, eye, target, fov_deg=20, width=64, height=48)
    walled = outside_view(world, None, eye, target, fov_deg=20, width=64, height=48)
    assert p.getBasePositionAndOrientation(wall, physicsClientId=world.client) == before
    kidney = np.array(KIDNEY["rgba"][:3]) * 255
    centre = seen[24, 32].astype(float)  # the kidney is what the picture's centre shows
    assert centre[0] > 1.5 * centre[1] and np.linalg.norm(centre - kidney) < 90
    assert np.abs(walled[24, 32].astype(float) - centre).max() > 30  # with the wall there it is hidden


def _former_largest_blob(img, rgb, min_pixels, tolerance):
    """skills.endoscope._largest_blob before it tested the saturation first (stop 12), verbatim."""
    from scipy import ndimage

    from skills.endoscope import MIN_SATURATION

    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    spread = np.maximum(np.maximum(r, g), b).astype(np.int16) - np.minimum(np.minimum(r, g), b)
    want = np.asarray(rgb, dtype=np.float32)
    want = want / want.sum()
    total = r.astype(np.float32) + g + b + np.float32(1e-3)
    dr, dg, db = r - want[0] * total, g - want[1] * total, b - want[2] * total
    match = (dr * dr + dg * dg + db * db < (tolerance * tolerance) * (total * total)) & (spread > MIN_SATURATION)
    vs, us = np.nonzero(match)
    if len(vs) < min_pixels:
        return None
    v0, u0 = int(vs.min()), int(us.min())
    box = match[v0:int(vs.max()) + 1, u0:int(us.max()) + 1]
    labels, n = ndimage.label(box)
    sizes = np.bincount(labels.ravel())[1:]
    best = int(np.argmax(sizes)) + 1
    if sizes[best - 1] < min_pixels:
        return None
    vs, us = np.nonzero(labels == best)
    return vs + v0, us + u0


def _same_blob(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return all(np.array_equal(x, y) and x.dtype == y.dtype for x, y in zip(a, b))


def test_the_blob_finder_gives_the_former_whole_image_answer_pixel_for_pixel(scene):
    """The chromaticity is now computed on the saturated pixels only: on rendered frames (both
    markers, in and out of the view), on windows cut from them (views into the frame, as
    detect_marker passes them) and on a synthetic image of saturated non-marker colours and
    equal-sized blobs, it finds the very pixels the former code found, or nothing where it did."""
    from skills.endoscope import CHROMA_TOLERANCE, MIN_PIXELS, _largest_blob

    world, abdomen = scene
    cam = _camera(world, MovingMagnet(world))
    world.run_for(0.3)
    rng = np.random.default_rng(11)
    images = []
    for k in range(6):
        tool = np.array([rng.uniform(-0.02, 0.06), rng.uniform(-0.04, 0.04), rng.uniform(0.04, 0.11)])
        hand = tool + np.array([-0.075, -0.035, 0.0]) if k < 5 else (0.2, 0.15, 0.05)
        abdomen.place_surgeon(hand, tool)
        frame = cam.render()
        images += [frame.rgb, frame.rgb[20:69, 40:89], frame.rgb[:30, 130:], frame.rgb[100:, :7]]
    synthetic = rng.integers(0, 256, size=(120, 160, 3)).astype(np.uint8)  # mostly saturated, few matches
    for (v, u) in ((10, 10), (10, 40), (60, 100)):  # three 5 x 5 magenta squares: a tie, the first wins
        synthetic[v - 1:v + 6, u - 1:u + 6] = (128, 128, 128)  # a grey border: no random neighbour joins
        synthetic[v:v + 5, u:u + 5] = (230, 20, 200)
    images.append(synthetic)
    tie = _largest_blob(synthetic, (0.9, 0.1, 0.8), MIN_PIXELS, CHROMA_TOLERANCE)
    assert tie is not None and len(tie[0]) == 25 and (int(tie[0].min()), int(tie[1].min())) == (10, 10)
    found = 0
    for img in images:
        for rgb in (*MARKER_RGB.values(), (0.9, 0.1, 0.8)):
            want = _former_largest_blob(img, rgb, MIN_PIXELS, CHROMA_TOLERANCE)
            got = _largest_blob(img, rgb, MIN_PIXELS, CHROMA_TOLERANCE)
            assert _same_blob(got, want)
            found += want is not None
    assert found >= 12  # the comparison saw blobs, not only empty answers


def test_the_frames_colour_is_the_render_buffers_rgb_byte_for_byte():
    """The colour is copied out of the renderer's RGBA buffer channel by channel: the bytes of
    ``rgba[..., :3]``, alpha dropped, in an (H, W, 3) array of its own."""
    from scenes.sim.magnetic_camera import _rgb_of

    rgba = np.random.default_rng(13).integers(0, 256, size=(120, 160, 4)).astype(np.uint8)
    rgb = _rgb_of(rgba)
    assert rgb.dtype == np.uint8 and rgb.shape == (120, 160, 3) and rgb.flags.c_contiguous
    assert np.array_equal(rgb, rgba[..., :3]) and not np.shares_memory(rgb, rgba)


def test_the_blob_finder_labels_with_scipys_default_connectivity():
    from scipy import ndimage

    from skills.endoscope import FOUR_CONNECTED

    assert np.array_equal(FOUR_CONNECTED, ndimage.generate_binary_structure(2, 1))
    assert FOUR_CONNECTED.dtype == bool


def test_the_separation_in_floats_is_the_former_numpy_figure(scene):
    """The separation the Hall sensor reads is computed in floats: at every step of a magnet
    that drags, lifts and loses the camera, it equals the former numpy expression to the bit."""
    world, _ = scene
    magnet = MovingMagnet(world, speed=0.05, start=0.2, stop=1.0, lift=0.0)
    cam = _camera(world, magnet)
    for k in range(180):
        if k == 120:
            magnet.lift = 0.06  # pulled away: the camera falls
        world.step()
        former = float(np.linalg.norm(cam.magnet_pose()[:3, 3] - cam._internal_magnet(cam.pose())))
        assert cam.separation() == former, k
    assert cam.separation() > COUPLING.lost_separation / 2  # the states compared include a falling camera
