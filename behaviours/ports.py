"""How a node's ports are wired, in BehaviorTree.CPP's attribute syntax.

A port is wired either to a blackboard entry, written ``{cubes/red}``, or to a direct value,
written as it is (``red``, ``0.3``).  :func:`remapping` turns such an attribute value into the
key py_trees' ports read (``/cubes/red``, or a constant placeholder);
:class:`PortSpecMixin` remembers the attribute values a node was wired with, so that a tree
can be written back exactly as it was built (the exporter reads ``node.port_spec``).
"""

from __future__ import annotations

from typing import Any

from py_trees.ports import CONST_PREFIX, DOT_REPLACEMENT, PortsMixin, decode_const_value

from .errors import ProgramError

__all__ = ["PortSpecMixin", "remapping", "is_reference"]


def is_reference(value: str) -> bool:
    """Is ``value`` a blackboard reference ``{key}`` (rather than a direct value)?"""
    value = str(value)
    return value.startswith("{") and value.endswith("}") and value.count("{") == 1 and value.count("}") == 1


def remapping(value: Any) -> str:
    """The key py_trees' ports read for an attribute value (``{k}`` -> ``/k``, ``red`` -> a constant)."""
    value = str(value)
    if is_reference(value):
        key = value[1:-1]
        return key if key.startswith("/") else "/" + key
    if "{" in value or "}" in value:
        raise ProgramError(f"malformed blackboard reference {value!r}: expected '{{key}}'")
    return "/" + CONST_PREFIX + value.replace(".", DOT_REPLACEMENT)


class PortSpecMixin(PortsMixin):
    """Remember how each port was wired, as the XML attribute that wired it.

    ``port_spec`` maps a port to ``"{cubes/red}"`` (a blackboard key) or ``"red"`` (a direct
    value).  Both ways of building a node (:meth:`behaviours.registry.NodeRegistry.create` and
    the py_trees XML parser) go through :meth:`setup_ports`, so the exporter reads the wiring
    back from here.
    """

    def setup_ports(self, port_remappings: dict | None = None, subtree_namespace: str = "/",
                    logger: Any = None) -> None:
        spec: dict[str, str] = {}
        for port, key in (port_remappings or {}).items():
            if CONST_PREFIX in key:
                spec[port] = decode_const_value(key)
            else:
                spec[port] = "{" + str(key).lstrip("/") + "}"
        self.port_spec = spec
        super().setup_ports(port_remappings=port_remappings, subtree_namespace=subtree_namespace, logger=logger)

    def read_input(self, port: str) -> Any:
        """The value on an input port; :class:`NoDataAvailable` says which key is still empty."""
        return self.get_input(port)

    def direct_value(self, port: str) -> str | None:
        """The direct value ``port`` was wired to (``None`` if it reads a blackboard key or is unwired)."""
        value = getattr(self, "port_spec", {}).get(port)
        return None if value is None or is_reference(value) else value
