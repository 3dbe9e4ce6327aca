"""Random planar chains, configurations and impacts for the impulse-model tests (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from dynamics.robot import Base, Link, Robot

finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def links(draw, index: int, offset: bool = True):
    length = draw(st.floats(0.4, 1.6, **finite))
    cm = draw(st.floats(0.15, 0.85, **finite)) * length
    off = draw(st.floats(-0.3, 0.3, **finite)) * length if offset else 0.0
    mass = draw(st.floats(2.0, 60.0, **finite))
    # Radius of gyration between 10 % and 60 % of the length keeps every CoP on or near the link.
    k = draw(st.floats(0.1, 0.6, **finite)) * length
    return Link(name=f"link{index + 1}", mass=mass, inertia=mass * k * k, cm=cm, cm_offset=off,
                joint_distance=draw(st.floats(0.5, 1.0, **finite)) * length, length=length)


@st.composite
def robots(draw, n_min: int = 1, n_max: int = 4, actuation=None, last_offset: bool = True):
    n = draw(st.integers(n_min, n_max))
    ls = tuple(draw(links(i, offset=(i < n - 1) or last_offset)) for i in range(n))
    act = actuation or draw(st.sampled_from(("free", "reaction_wheel", "thrusters")))
    base = Base(mass=draw(st.floats(20.0, 800.0, **finite)), inertia=draw(st.floats(2.0, 200.0, **finite)),
                mount=(draw(st.floats(-0.8, 0.8, **finite)), draw(st.floats(-0.8, 0.8, **finite))), actuation=act)
    return Robot(name="random", base=base, links=ls)


@st.composite
def states(draw, robot: Robot):
    """(q, v): a random pose and random pre-impact velocities."""
    pos = [draw(st.floats(-3.0, 3.0, **finite)) for _ in range(2)]
    ang = [draw(st.floats(-math.pi, math.pi, **finite)) for _ in range(robot.n + 1)]
    v = [draw(st.floats(-1.0, 1.0, **finite)) for _ in range(robot.nv)]
    return np.array(pos + ang), np.array(v)


def rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def cross2(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def cm_line(link: Link) -> np.ndarray:
    """Unit vector from the joint to the CM, link frame."""
    return np.array([link.cm, link.cm_offset]) / link.rho
