"""Stand-ins for the surgical skills (the testing kit's name for :mod:`behaviours.standins`)."""

from behaviours.standins import (ARM_OF, DURATIONS_S, STANDINS, SURGICAL_PORTS, StandIn, StandInArms,  # noqa: F401
                                 standin_registry)

__all__ = ["StandIn", "STANDINS", "StandInArms", "standin_registry", "DURATIONS_S", "SURGICAL_PORTS", "ARM_OF"]
