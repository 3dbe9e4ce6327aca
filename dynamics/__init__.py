"""Symbolic free-floating multibody dynamics of planar space manipulators (CasADi)."""

from .errors import ConfigError, ModelError, PreimpactError
from .multibody import Multibody
from .robot import Base, Link, Robot, load_robot, planar_chain, robot_from_dict

__all__ = ["Base", "ConfigError", "Link", "ModelError", "Multibody", "PreimpactError", "Robot", "load_robot",
           "planar_chain", "robot_from_dict"]
