"""The ``therblig`` pytest plugin: the testing kit's fixtures in every test file, with no import.

Installed with therblig (entry point ``pytest11``, name ``therblig``), so ``pip install therblig``
and a test file are all a user needs.  From a source checkout that is not installed, enable it
with ``pytest -p therblig.testing.plugin`` or ``pytest_plugins = ["therblig.testing.plugin"]``
in a top-level ``conftest.py`` (not both, and neither when it is installed: pytest refuses a
plugin registered twice).

Fakes (no physics, milliseconds per test):

* ``fake_world``: a :class:`~therblig.testing.fakes.FakeWorld` (red, green and blue cubes on a
  table; every motion takes 3 ticks; script slips, hidden cubes and knocks on it);
* ``fake_arm``, ``fake_camera``: its arm and its top camera; ``fake_base``: a mobile base;
  ``fake_rig``: a magnetic endoscope rig showing a magenta marker at the image centre;
* ``manual_clock``: a :class:`~behaviours.bt.clock.ManualClock` at 0 s;
* ``blackboard``: py_trees' process-wide blackboard, emptied before and after the test;
* ``run_log``: ``run_log(tree, clock=None)`` attaches a run recorder writing into the test's
  temporary folder and returns it; ``read_log(recorder.path)`` reads it back.

Simulated scenes (PyBullet, DIRECT mode; closed after the test, pass or fail):

* ``cube_world``: a factory, ``scene = cube_world(seed=3)``;
* ``teleop_arena``: the walled arena with the Pioneer 3-DX;
* ``surgical_scene``: the abdomen with the magnetic endoscope rig.

pytest imports every installed plugin at every start, in every project; this module therefore
imports only pytest, and each fixture imports what it needs when a test asks for it.
"""

from __future__ import annotations

from contextlib import ExitStack

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "simulation: a test that runs the PyBullet simulation (slow-ish)")


@pytest.fixture
def blackboard():
    """py_trees' blackboard, empty at the start and the end (it is global to the process)."""
    import py_trees

    py_trees.blackboard.Blackboard.clear()
    yield py_trees.blackboard.Blackboard
    py_trees.blackboard.Blackboard.clear()


@pytest.fixture
def fake_world(blackboard):
    """A FakeWorld: red, green and blue cubes on a table, 3 ticks per motion, an empty blackboard."""
    from .fakes import FakeWorld

    return FakeWorld()


@pytest.fixture
def fake_arm(fake_world):
    """The fake world's arm (observer hook, joint limits, gripper, top camera; no kinematics)."""
    return fake_world.arm


@pytest.fixture
def fake_camera(fake_world):
    """The fake world's top-down RGB-D camera: it draws the cubes that are not hidden."""
    return fake_world.arm.cameras["top"]


@pytest.fixture
def fake_base():
    """A FakeMobileBase at the origin: it follows velocity profiles exactly, ranges are scripted."""
    from .mobile import FakeMobileBase

    return FakeMobileBase()


@pytest.fixture
def fake_rig():
    """A FakeRig (``skills.endoscope.CameraRig``): frames with a magenta marker near the centre."""
    from .endoscope import FakeRig

    return FakeRig()


@pytest.fixture
def manual_clock():
    """A ManualClock at 0 s for the tree (``tree.setup(clock=manual_clock)``), moved by the test."""
    from behaviours.bt.clock import ManualClock

    return ManualClock()


@pytest.fixture
def run_log(tmp_path):
    """``run_log(tree, clock=None, name="run-log.jsonl")`` → an attached RunRecorder (closed after the test)."""
    from behaviours.bt.recorder import RunRecorder

    recorders = []

    def attach(tree, clock=None, name: str = "run-log.jsonl") -> RunRecorder:
        recorder = RunRecorder(tmp_path / name, clock=clock).attach(tree)
        recorders.append(recorder)
        return recorder

    yield attach
    for recorder in recorders:
        recorder.close()


@pytest.fixture
def cube_world(blackboard):
    """``cube_world(seed=0, **options)`` → a CubeStackingWorld; every one made is closed after the test."""
    from . import scenes

    with ExitStack() as stack:
        yield lambda seed=0, **options: stack.enter_context(scenes.cube_world(seed, **options))


@pytest.fixture
def teleop_arena(blackboard):
    """The teleoperation arena (``.world``, ``.arena``, ``.base``: a simulated Pioneer 3-DX), closed after the test."""
    from . import scenes

    with scenes.teleop_arena() as arena:
        yield arena


@pytest.fixture
def surgical_scene(blackboard):
    """The abdomen and the magnetic endoscope rig (``.world``, ``.abdomen``, ``.rig``), closed after the test."""
    from . import scenes

    with scenes.surgical_scene() as scene:
        yield scene
