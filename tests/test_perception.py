"""The cube detector: chroma segmentation, square yaw, and back-projection of a top face."""

import numpy as np
import pytest

from skills.errors import PerceptionError
from skills.perception import colour_mask, locate_cube, square_yaw
from skills.robot import CameraIntrinsics, RGBDImage


def _square(yaw, half=0.025, n=40):
    g = np.linspace(-half, half, n)
    xx, yy = np.meshgrid(g, g)
    pts = np.stack([xx.ravel(), yy.ravel()], 1)
    c, s = np.cos(yaw), np.sin(yaw)
    return pts @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("yaw_deg", [-40, -12, 0, 7, 30, 44])
def test_square_yaw_recovers_the_rotation_modulo_a_quarter_turn(yaw_deg):
    yaw = np.deg2rad(yaw_deg)
    est = square_yaw(_square(yaw))
    diff = (est - yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4
    assert abs(np.rad2deg(diff)) < 1.0


def test_colour_mask_separates_saturated_colours_from_grey_and_shadow():
    rgb = np.array([[[200, 30, 30], [30, 180, 40], [40, 40, 210], [128, 128, 128], [20, 5, 5]]], np.uint8)
    assert colour_mask(rgb, "red").tolist() == [[True, False, False, False, False]]
    assert colour_mask(rgb, "green").tolist() == [[False, True, False, False, False]]
    assert colour_mask(rgb, "blue").tolist() == [[False, False, True, False, False]]


def test_unknown_colour_and_bad_images_are_refused():
    with pytest.raises(PerceptionError, match="unknown colour 'pink'"):
        colour_mask(np.zeros((4, 4, 3), np.uint8), "pink")
    with pytest.raises(PerceptionError, match="RGB image"):
        colour_mask(np.zeros((4, 4), np.uint8), "red")


def _looking_down(height, cube_centre, size=0.05, yaw=0.3, w=160):
    """A synthetic RGB-D frame of a cube's top face seen by a camera looking straight down."""
    k = CameraIntrinsics(w, w, fx=150.0, fy=150.0, cx=(w - 1) / 2, cy=(w - 1) / 2)
    # Camera at (0, 0, height), z forward = world -z, x right = world x, y down = world -y.
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = np.diag([1.0, -1.0, -1.0])
    world_from_camera[2, 3] = height
    top_z = cube_centre[2] + size / 2
    depth = np.full((w, w), height, np.float32)  # the table at z = 0
    rgb = np.full((w, w, 3), 110, np.uint8)
    v, u = np.mgrid[0:w, 0:w]
    x = (u - k.cx) / k.fx * (height - top_z)
    y = -(v - k.cy) / k.fy * (height - top_z)
    c, s = np.cos(yaw), np.sin(yaw)
    lx = (x - cube_centre[0]) * c + (y - cube_centre[1]) * s
    ly = -(x - cube_centre[0]) * s + (y - cube_centre[1]) * c
    on_top = (np.abs(lx) <= size / 2) & (np.abs(ly) <= size / 2)
    depth[on_top] = height - top_z
    rgb[on_top] = (30, 40, 200)
    return RGBDImage(rgb, depth, k, world_from_camera, timestamp=1.5)


def test_locate_cube_back_projects_the_top_face_to_the_cube_centre():
    centre = np.array([0.031, -0.018, 0.025])
    est = locate_cube(_looking_down(0.6, centre), "blue")
    assert np.linalg.norm(est.position - centre) < 0.004
    diff = (est.yaw - 0.3 + np.pi / 4) % (np.pi / 2) - np.pi / 4
    assert abs(diff) < np.deg2rad(3)
    assert est.time == 1.5 and est.source == "top"


def test_locate_cube_says_which_cube_is_missing():
    with pytest.raises(PerceptionError, match="red cube not visible"):
        locate_cube(_looking_down(0.6, np.array([0.0, 0.0, 0.025])), "red")
