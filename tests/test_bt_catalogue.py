"""The catalogue: every BT.CPP tag builds from its XML attributes, gives them back, and refusals name the reason."""

import py_trees
import pytest

from behaviours.bt.actions import AlwaysSuccess
from behaviours.bt.base import NodeConfigurationError
from behaviours.bt.catalogue import CATALOGUE, REFUSED, build_node, lookup, node_attributes
from behaviours.bt.prepost import Conditions
from therblig.testing.leaves import tick


def _leaf():
    return AlwaysSuccess()


def _minimal(tag):
    kind = CATALOGUE[tag]
    attrs = {p.name: {"int": "2", "unsigned int": "10", "bool": "true", "BT::NodeStatus": "FAILURE"}.get(
        p.bt_type, "x := 1" if p.name in ("code", "if") else "{k}") for p in kind.ports if p.required}
    n = kind.max_children if kind.max_children is not None else 2
    return attrs, [_leaf() for _ in range(max(kind.min_children, n))]


@pytest.mark.parametrize("tag", sorted(CATALOGUE))
def test_every_tag_builds_and_gives_its_attributes_back(tag):
    attrs, children = _minimal(tag)
    attrs = {"name": f"my {tag} v1.2", **attrs, "_description": "from Groot2"}
    node = build_node(tag, attrs, children)
    assert isinstance(node, CATALOGUE[tag].cls) and node.name == f"my {tag} v1.2"
    assert node_attributes(node) == (tag, attrs)


def test_unnamed_nodes_are_named_by_their_tag_as_bt_cpp_does():
    assert build_node("Sequence", {}, [_leaf()]).name == "Sequence"


def test_conditions_wrap_the_node_and_round_trip():
    attrs = {"name": "guarded", "_skipIf": "done", "_onSuccess": "n := 1"}
    node = build_node("AlwaysFailure", attrs)
    assert isinstance(node, Conditions)
    assert node_attributes(node) == ("AlwaysFailure", attrs)


def test_retry_minus_one_retries_for_ever():
    node = build_node("RetryUntilSuccessful", {"num_attempts": "-1"}, [_leaf()])
    assert node.num_attempts == -1 and tick(node) == ["SUCCESS"]


@pytest.mark.parametrize("tag, attrs, nchildren, message", [
    ("Selector", {}, 1, "write Fallback"),
    ("SequenceStar", {}, 1, "SequenceWithMemory"),
    ("Sequence", {"memory": "true"}, 1, "py_trees' option"),
    ("RetryUntilSuccessful", {"num_failures": "2"}, 1, "write num_attempts"),
    ("Retry", {"num_failures": "2"}, 1, "RetryUntilSuccessful"),
    ("Timeout", {"msec": "{t}"}, 1, "not a {key} reference"),
    ("Timeout", {}, 1, "missing required port msec"),
    ("Repeat", {"num_cycles": "-3"}, 1, "-1"),
    ("Inverter", {}, 2, "exactly 1 child"),
    ("IfThenElse", {}, 4, "2 to 3 children"),
    ("Script", {"code": "a & b"}, 0, "bitwise"),
    ("Sleep", {"msec": "10", "colour": "red"}, 0, "unknown attribute 'colour'"),
    ("Fancy", {}, 0, "not a BehaviorTree.CPP standard node"),
    ("AlwaysSuccess", {"_while": "x ~ 1"}, 0, "column 3"),
    ("Parallel", {"success_count": "3"}, 2, "can never succeed"),
])
def test_what_bt_cpp_reads_otherwise_is_refused_with_the_reason(tag, attrs, nchildren, message):
    with pytest.raises(NodeConfigurationError) as info:
        build_node(tag, attrs, [_leaf() for _ in range(nchildren)])
    assert message in str(info.value)


def test_every_refused_tag_has_a_reason():
    for tag, reason in REFUSED.items():
        with pytest.raises(NodeConfigurationError, match="not supported"):
            lookup(tag)
        assert reason


def test_the_documentation_lists_every_supported_and_refused_tag():
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "bt-cpp.md").read_text()
    for tag in [*CATALOGUE, *REFUSED]:
        assert f"| `{tag}` |" in page, tag
