"""Fuzzing (issue 14): every loader refuses damaged and ill-typed files with its own one-line
error, and the command line never exits with anything but 0, 1 or 2.

Bounded so that the suite stays fast (a few examples per loader, hypothesis' database off);
``therblig bench fuzz --minutes N`` plays the same cases for longer.
"""

import functools
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from therblig.testing import fuzz

# no shrinking: a failure is reported as found (shrinking a model file can take minutes)
PHASES = (Phase.explicit, Phase.generate)
FUZZ = settings(max_examples=8, deadline=None, database=None, derandomize=True, phases=PHASES,
                suppress_health_check=[HealthCheck.too_slow])
FOLDER = Path(tempfile.mkdtemp(prefix="therblig-fuzz-"))


@functools.lru_cache(maxsize=None)
def valid(name):
    """(loader, path, bytes) of a valid file of each kind, written once per run."""
    loader = fuzz.loaders()[name]
    folder = FOLDER / name
    folder.mkdir(exist_ok=True)
    path = loader.make(folder)
    return loader, path, path.read_bytes()


damage = st.one_of(
    st.tuples(st.just("flip"), st.lists(st.integers(0, 2**40), min_size=1, max_size=3)),
    st.tuples(st.just("cut"), st.integers(0, 2**40)),
    st.tuples(st.just("splice"), st.integers(0, 2**40), st.binary(min_size=1, max_size=16), st.integers(0, 8)),
)


def _damaged(data, how):
    if how[0] == "flip":
        return fuzz.flip_bits(data, how[1])
    if how[0] == "cut":
        return fuzz.cut(data, how[1])
    return fuzz.splice(data, how[1], how[2], how[3])


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=12)


@pytest.mark.parametrize("name", fuzz.LOADER_NAMES)
@FUZZ
@given(how=damage)
def test_a_damaged_file_is_refused_with_the_loaders_own_error(name, how):
    loader, path, data = valid(name)
    changed = _damaged(data, how)
    case = FOLDER / name / "case.bin"
    case.write_bytes(changed)
    outcome, detail = fuzz.run_case(loader, case)
    assert outcome != "crash", detail
    if loader.sealed and changed != data:
        assert outcome == "refused", f"damaged {name} loaded ({how})"


@pytest.mark.parametrize("name", [n for n in fuzz.LOADER_NAMES if n != "program"])
@FUZZ
@given(pick=st.integers(0, 10_000), value=json_values)
def test_any_json_value_in_any_metadata_field_loads_or_is_refused_in_one_line(name, pick, value):
    loader, path, _ = valid(name)
    meta = loader.meta(path)
    fields = fuzz.meta_fields(meta)
    edited = fuzz.with_field(meta, fields[pick % len(fields)], value)
    case = loader.rewrite(path, edited, FOLDER / name / "meta-case.npz")
    outcome, detail = fuzz.run_case(loader, case)
    assert outcome != "crash", f"{fields[pick % len(fields)]} = {value!r}: {detail}"


@settings(max_examples=30, deadline=None, database=None, derandomize=True, phases=PHASES)
@given(argv=st.lists(st.sampled_from(fuzz.argv_words()) | st.sampled_from(fuzz.HOSTILE_VALUES) | st.text(max_size=8),
                     min_size=1, max_size=6))
def test_the_command_line_exits_0_1_or_2_and_never_shows_a_traceback(argv):
    outcome, detail = fuzz.run_argv(argv)
    assert outcome != "crash", f"{argv}: {detail}"


def test_the_fuzz_cases_can_fail():
    """The harness itself: a loader that raises anything but its error is a crash."""
    loader, path, _ = valid("run-log")
    broken = fuzz.Loader("broken", loader.make, lambda p: {}["missing"], loader.error, False)
    assert fuzz.run_case(broken, path)[0] == "crash"
    assert fuzz.run_case(loader, path)[0] == "loaded"


@pytest.mark.parametrize("value", [2**70, -(2**70), 10**400])
def test_an_integer_beyond_any_float_in_a_colour_is_refused(value):
    """Found by ``bench fuzz``: np.isfinite of such an integer raised TypeError."""
    loader, path, _ = valid("demonstration")
    case = loader.rewrite(path, fuzz.with_field(loader.meta(path), ("colours", "blue", 1), value),
                          FOLDER / "demonstration" / "huge.npz")
    assert fuzz.run_case(loader, case)[0] == "refused"
