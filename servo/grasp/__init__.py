"""Grasps (predefined per object) and, later, slip monitoring (paper 004 §6.2)."""

from servo.grasp.grasps import Grasp, choose_grasp, predefined_grasps

__all__ = ["Grasp", "choose_grasp", "predefined_grasps"]
