"""Every difficulty constant of the hand-image generator, in one place.

These are fixed.  Benchmarks and tests read them and never change them; a result is only
meaningful for the generator it was measured on, so a change here is a change of the data
set and must be reported as such (bump ``GENERATOR_VERSION``).
"""

from __future__ import annotations

GENERATOR_VERSION = 1

# -- the hand -------------------------------------------------------------------------------
HAND_SIZE_RANGE = (0.75, 1.25)        # scale of the nominal hand (palm 8.5 cm wide)
SKIN_TONES = (                        # base RGB (0..1) of the skin, light to dark
    (0.96, 0.80, 0.69),
    (0.90, 0.69, 0.56),
    (0.80, 0.58, 0.44),
    (0.66, 0.46, 0.33),
    (0.50, 0.34, 0.24),
)
SKIN_TONE_JITTER = 0.03               # per-subject uniform jitter of each RGB channel
SLEEVE_RGB = (0.35, 0.36, 0.38)       # the shirt cuff round the forearm
JOINT_NOISE_DEG = 6.0                 # std of per-image joint-angle noise round a shape
ROTATION_RANGE_DEG = 90.0             # hand yaw drawn from +-this about "fingers away"
TILT_NOISE_DEG = 5.0                  # std of roll/pitch of the hand about the neutral
GRASP_HEIGHT_RANGE = (0.025, 0.16)    # m, grasp point above the desk in single images

# -- the camera -----------------------------------------------------------------------------
IMAGE_SIZE = 200                      # pixels, square (§5.2)
CAMERA_HEIGHT = 0.90                  # m above the desk top
CAMERA_FOV_DEG = 34.0                 # vertical field of view -> about 0.55 m of desk
PIXEL_NOISE_STD = {"on": 2.0, "off": 4.0}   # std of sensor noise before the exposure gain, 8-bit levels

# -- lighting (§5.1: light on / light off with one lamp in the upper-right corner) ----------
LIGHTING = {
    "on": dict(direction=(0.2, -0.3, 1.0), colour=(1.0, 1.0, 1.0), ambient=0.62, diffuse=0.45,
               specular=0.05, lamp_gain=0.0, exposure=1.0),
    "off": dict(direction=(1.0, 1.0, 0.7), colour=(1.0, 0.86, 0.66), ambient=0.30, diffuse=0.55,
                specular=0.05, lamp_gain=0.50, exposure=1.3),
}
# "off": the room light is off; a warm lamp at the image's upper-right corner lights the
# desk.  Its fall-off across the image is the gain 1 - lamp_gain * (d / d_max), d the pixel's
# distance from that corner; the renderer's own light is directional, so the fall-off is
# applied to the rendered image.  ``exposure`` is the camera's gain (its auto-exposure opens
# up in the dark room), applied after the sensor noise, so the dark image is also noisier.

# -- demonstrations -------------------------------------------------------------------------
FRAME_RATE = 15.0                     # frames per second of a rendered demonstration
HAND_SPEED = 0.35                     # m/s, mean speed of transports (minimum-jerk profile)
SHAPE_CHANGE_S = 0.45                 # s, duration of one shape-to-shape transition
DWELL_S = 0.35                        # s, the hand rests this long in each key shape
REACH_YAW_NOISE_DEG = 20.0             # std of the hand's yaw about the shoulder-to-cube line
POINT_FIRST_PROB = 0.3                # chance that the teacher points at a cube before reaching
DEMO_LIGHT_SWITCH_PROB = 0.5          # chance that the light is switched during a demo
# More than three cubes, or the pads: the wide layout (three cubes without pads keep the original
# layout of every seed, so the data of GENERATOR_VERSION 1 is unchanged).  Cube centres are drawn
# one at a time in this desk rectangle [m, about the camera's centre], apart from each other and
# from the pads (which lie near the teacher's edge, y = -0.20).
WIDE_LAYOUT_X = (-0.17, 0.17)
WIDE_LAYOUT_Y = (-0.12, 0.19)
WIDE_LAYOUT_GAP = 0.10                # m between cube centres
WIDE_LAYOUT_PAD_GAP = 0.09            # m from a cube centre to a pad centre
