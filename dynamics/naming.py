"""Names of a robot's coordinates, velocities, actuators, joints and links.

Every output (JSON, CSV, Parquet, reports, plots) takes its labels from here, so one
quantity has one name everywhere. The planar :class:`~dynamics.robot.Robot` and the
spatial :class:`~dynamics.spatial.model.SpatialRobot` both mix in :class:`Named`;
each supplies ``_base_q`` (names and units of its base coordinates), ``_base_v`` and
``_base_actuators``.

Units are written as key suffixes (``base_x_m``, ``joint1_rad_s``): ``m``, ``rad``,
``m_s`` (m/s), ``rad_s`` (rad/s), ``N``, ``Nm`` (N m); a quaternion component has none.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Actuator:
    """One entry of the actuator vector tau."""

    name: str
    """Label used in every output (``wheel``, ``thrust_x``, a joint name)."""
    index: int
    """Index of the velocity coordinate it drives (into v)."""
    unit: str
    """``N`` (a base force) or ``Nm`` (a torque)."""
    limit: float
    """Saturation level, in ``unit`` (``inf`` when not limited)."""

    @property
    def key(self) -> str:
        """``<name>_<unit>``: the label of a column or key that holds this actuator's value."""
        return unit_key(self.name, self.unit)


def unit_key(name: str, unit: str) -> str:
    """``name_unit`` (just ``name`` for a dimensionless quantity)."""
    return f"{name}_{unit}" if unit else name


class Named:
    """What the planar and the spatial robot share: sizes, names (see the module docstring) and
    the labels of the robot parameter vector (``parameter_values()``: the numbers the compiled
    code takes as an input, so a robot with other numbers never recompiles)."""

    # Supplied by the robot class: the fields of the base and of each link that enter the
    # parameter vector, in order.
    _PARAMETERS_BASE: tuple[str, ...] = ()
    _PARAMETERS_LINK: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of revolute joints."""
        return len(self.links)

    @property
    def total_mass(self) -> float:
        """Base plus link masses, kg."""
        return self.base.mass + sum(link.mass for link in self.links)

    def parameter_names(self) -> tuple[str, ...]:
        """Labels of ``parameter_values()``: ``base.<field>`` for the base fields, then
        ``links[i].<field>`` for i = 0..n-1 (units as the fields' docstrings say)."""
        return (tuple(f"base.{f}" for f in self._PARAMETERS_BASE)
                + tuple(f"links[{i}].{f}" for i in range(self.n) for f in self._PARAMETERS_LINK))

    @property
    def parameter_count(self) -> int:
        """Length of the robot parameter vector (4 + 6 n planar, 16 + 19 n spatial)."""
        return len(self._PARAMETERS_BASE) + len(self._PARAMETERS_LINK) * self.n

    def structure_key(self) -> tuple:
        """What the symbolic graphs depend on besides the parameter vector: kind, number of
        links and base actuation (equal keys: one compiled library serves both robots)."""
        return (self.kind, self.n, self.base.actuation)

    # Supplied by the robot class: ((name, unit), ...) of the base coordinates and velocities, and
    # the base actuators as (name, v index, unit, limit).
    def _base_q(self) -> tuple[tuple[str, str], ...]:
        raise NotImplementedError

    def _base_v(self) -> tuple[tuple[str, str], ...]:
        raise NotImplementedError

    def _base_actuators(self) -> tuple[Actuator, ...]:
        raise NotImplementedError

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the revolute joints 1..n (they also name the joints' coordinates and actuators)."""
        return tuple(self._joint_name(i) for i in range(self.n))

    @property
    def link_names(self) -> tuple[str, ...]:
        """Names of links 1..n."""
        return tuple(link.name for link in self.links)

    @property
    def q_names(self) -> tuple[str, ...]:
        """One name per entry of q: the base coordinates, then the joint names."""
        return tuple(n for n, _ in self._base_q()) + self.joint_names

    @property
    def q_units(self) -> tuple[str, ...]:
        """Unit token of each entry of q."""
        return tuple(u for _, u in self._base_q()) + ("rad",) * self.n

    @property
    def v_names(self) -> tuple[str, ...]:
        """One name per entry of v: the base velocities, then the joint names."""
        return tuple(n for n, _ in self._base_v()) + self.joint_names

    @property
    def v_units(self) -> tuple[str, ...]:
        """Unit token of each entry of v."""
        return tuple(u for _, u in self._base_v()) + ("rad_s",) * self.n

    @property
    def q_keys(self) -> tuple[str, ...]:
        """``<q name>_<unit>``: the keys of a coordinate vector in JSON and CSV."""
        return tuple(unit_key(n, u) for n, u in zip(self.q_names, self.q_units))

    @property
    def v_keys(self) -> tuple[str, ...]:
        """``<v name>_<unit>``: the keys of a velocity vector in JSON and CSV."""
        return tuple(unit_key(n, u) for n, u in zip(self.v_names, self.v_units))

    @property
    def actuators(self) -> tuple[Actuator, ...]:
        """The entries of tau, in order: the base actuators, then one motor per joint."""
        nb = len(self._base_v())
        joints = tuple(Actuator(self._joint_name(i), nb + i, "Nm", float(link.torque_limit))
                       for i, link in enumerate(self.links))
        return self._base_actuators() + joints

    @property
    def actuated(self) -> tuple[int, ...]:
        """Indices into v of the actuated coordinates, in tau order."""
        return tuple(a.index for a in self.actuators)

    @property
    def actuator_names(self) -> tuple[str, ...]:
        """Labels of the entries of tau."""
        return tuple(a.name for a in self.actuators)

    @property
    def torque_limits(self) -> tuple[float, ...]:
        """Saturation level of each actuator (N for a base force, N m otherwise; inf: none)."""
        return tuple(a.limit for a in self.actuators)

    def joint_index(self, name: str) -> int:
        """0-based index of the joint called ``name`` (ValueError naming the joints if unknown)."""
        names = self.joint_names
        if name not in names:
            raise ValueError(f"robot {self.name!r} has no joint {name!r} (joints: {', '.join(names)})")
        return names.index(name)
