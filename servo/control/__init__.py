"""Servo laws on numpy arrays [004 §5.4]: no simulator, unit-testable."""

from servo.control.coarse import TransportGains, transport_command
from servo.control.law import Convergence, saturate_twist
from servo.control.pbvs import PbvsGains, pbvs_error, pbvs_twist

__all__ = [
    "Convergence",
    "PbvsGains",
    "TransportGains",
    "pbvs_error",
    "pbvs_twist",
    "saturate_twist",
    "transport_command",
]
