"""Grasps (predefined per object) and slip monitoring by vision [004 §6.2]."""

from servo.grasp.grasps import Grasp, choose_grasp, predefined_grasps
from servo.grasp.slip import SlipMonitorConfig, VisualSlipMonitor

__all__ = ["Grasp", "SlipMonitorConfig", "VisualSlipMonitor", "choose_grasp", "predefined_grasps"]
