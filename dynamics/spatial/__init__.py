"""Spatial (3-D) robots: a 6-DOF free-floating base carrying a chain of revolute joints."""

from .model import SpatialBase, SpatialLink, SpatialRobot
from .multibody import SpatialMultibody, parametric

__all__ = ["SpatialBase", "SpatialLink", "SpatialRobot", "SpatialMultibody", "parametric"]
