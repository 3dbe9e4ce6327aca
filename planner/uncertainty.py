"""Uncertain inputs of an impact and their distributions: the ``uncertain:`` mapping.

A campaign (``preimpact campaign``) and a robust plan draw cases from the same description::

    uncertain:
      contact_along_m: {dist: uniform, low: -0.02, high: 0.02}     # m, along the link axis
      contact_across_m: {dist: normal, mean: 0, sd: 0.005}         # m, across it
      direction_deg: {dist: truncnormal, mean: 0, sd: 2, low: -5, high: 5}
      impulse_rel: {dist: uniform, rel: 0.1}                       # |P| (1 + x)
      start_s: {dist: normal, mean: 0, sd: 0.002}                  # impact timing error
      duration_rel: {dist: uniform, low: -0.2, high: 0.2}
      approach_velocity_rel: {dist: grid, low: -0.1, high: 0.1, n: 3}
      target_mass_rel: {dist: uniform, rel: 0.1}
      target_inertia_rel: {dist: uniform, rel: 0.1}
      target_velocity_m_s: {dist: normal, mean: 0, sd: 0.005}
      q_deg: {dist: normal, mean: 0, sd: 0.2}                      # every joint, or a list per joint
      robot:
        "links[1].mass": {dist: uniform, rel: 0.1}                 # Robot.parameter_names()

Every entry is a *deviation* from the base problem's nominal value, in the unit its key names
(``_deg`` keys are converted to rad in the samples). ``rel: r`` makes it relative (the value is
nominal (1 + x)) and is a short form of the distribution's spread: ``uniform`` on [-r, r],
``normal`` with sd r, ``truncnormal`` with sd r cut at [-2r, 2r], ``grid`` of ``n`` (default 3)
points on [-r, r]. Grid inputs are crossed with each other: case i takes grid point
``i mod (product of the grid sizes)``; the other inputs are random.

:meth:`Uncertainty.sample` is deterministic for a seed, and case i gets the same values whatever
the batch it is drawn in (the draws come in blocks of :data:`BLOCK` cases, each column from its
own stream, ``numpy.random.default_rng([seed, block, column id])``): a campaign can draw its
batches on different workers, resume, or add an input without changing the other columns.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from dynamics.errors import ConfigError
from dynamics.schema import Node

DISTRIBUTIONS = ("uniform", "normal", "truncnormal", "grid")
#: Cases drawn per random block (the unit of :meth:`Uncertainty.sample`'s streams).
BLOCK = 1024
#: Most points of one grid, and of the product of every grid.
MAX_GRID = 1000
MAX_GRID_PRODUCT = 1_000_000
#: Most cases one :meth:`Uncertainty.sample` call draws (memory: cases x columns doubles).
MAX_SAMPLE = 5_000_000

#: The scalar inputs: YAML key -> (samples column, factor to SI, range kind, unit text, relative).
SCALARS = {
    "contact_along_m": ("contact_along_m", 1.0, "body_offset", "m", False),
    "contact_across_m": ("contact_across_m", 1.0, "body_offset", "m", False),
    "direction_deg": ("direction_error_rad", math.pi / 180, "angle", "deg", False),
    "impulse_rel": ("impulse_rel", 1.0, None, "", True),
    "start_s": ("start_s", 1.0, None, "s", False),
    "duration_rel": ("duration_rel", 1.0, None, "", True),
    "approach_velocity_rel": ("approach_velocity_rel", 1.0, None, "", True),
    "target_mass_rel": ("target_mass_rel", 1.0, None, "", True),
    "target_inertia_rel": ("target_inertia_rel", 1.0, None, "", True),
    "target_velocity_m_s": ("target_velocity_m_s", 1.0, "velocity", "m/s", False),
}
#: Keys of relative inputs whose factor (1 + x) must stay positive.
_POSITIVE_REL = ("impulse_rel", "duration_rel", "target_mass_rel", "target_inertia_rel")
#: Unit suffix of a robot parameter column, by the field after the last dot (planar and spatial).
_PARAM_UNITS = {"mass": "kg", "inertia": "kgm2", "cm": "m", "cm_offset": "m", "joint_distance": "m",
                "length": "m", "mount_x": "m", "mount_y": "m"}
_SPATIAL_UNITS = {"cm_x": "m", "cm_y": "m", "cm_z": "m", "Ixx": "kgm2", "Iyy": "kgm2", "Izz": "kgm2", "Ixy": "kgm2",
                  "Ixz": "kgm2", "Iyz": "kgm2", "mount_z": "m", "next_x": "m", "next_y": "m", "next_z": "m",
                  "mount_roll": "rad", "mount_pitch": "rad", "mount_yaw": "rad", "next_roll": "rad",
                  "next_pitch": "rad", "next_yaw": "rad", "axis_x": "", "axis_y": "", "axis_z": ""}
#: Robot parameters that must stay positive (masses, a planar inertia, principal-axis entries).
_POSITIVE_PARAM = ("mass", "inertia", "Ixx", "Iyy", "Izz")


@dataclass(frozen=True)
class Distribution:
    """One distribution of a deviation (in the SI unit of its input, or relative).

    ``kind`` is one of :data:`DISTRIBUTIONS`; ``low``/``high`` bound ``uniform`` and
    ``truncnormal`` (and make a ``grid`` with ``n`` points); ``mean``/``sd`` shape ``normal`` and
    ``truncnormal``; ``values`` are a grid's points.
    """

    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = 0.0
    sd: float = 0.0
    values: tuple[float, ...] = ()

    def support(self) -> tuple[float, float]:
        """Smallest and largest value a draw can take (inf for ``normal``)."""
        if self.kind == "grid":
            return min(self.values), max(self.values)
        if self.kind == "normal":
            return (-math.inf, math.inf) if self.sd > 0 else (self.mean, self.mean)
        return self.low, self.high

    def scaled(self, factor: float) -> "Distribution":
        """The same distribution of ``factor`` x the value (deg -> rad)."""
        return Distribution(self.kind, self.low * factor, self.high * factor, self.mean * factor, self.sd * factor,
                            tuple(v * factor for v in self.values))

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` random draws (not for grids)."""
        if self.kind == "uniform":
            return rng.uniform(self.low, self.high, n)
        if self.kind == "normal":
            return self.mean + self.sd * rng.standard_normal(n)
        if self.kind == "truncnormal":
            if self.sd == 0.0:
                return np.full(n, min(max(self.mean, self.low), self.high))
            from scipy.stats import truncnorm  # noqa: PLC0415 - scipy.stats is slow to import

            a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
            return truncnorm.rvs(a, b, loc=self.mean, scale=self.sd, size=n, random_state=rng)
        raise ValueError(f"{self.kind} is not a random distribution")


@dataclass(frozen=True)
class UncertainInput:
    """One uncertain input: where it was written, its samples column and its distribution (SI)."""

    key: str
    """YAML key path (``uncertain.contact_along_m``, ``uncertain.robot.links[1].mass``)."""
    column: str
    """Samples column (VOCAB key style, SI unit suffix)."""
    dist: Distribution
    """The deviation's distribution, SI (or relative when ``relative``)."""
    relative: bool = False
    """The column holds x of nominal (1 + x) (robot parameters given with ``rel``)."""
    parameter: str | None = None
    """Robot parameter name (:meth:`Robot.parameter_names`) for a robot number, else None."""
    joint: int | None = None
    """Joint index (0-based) for a ``q_deg`` entry, else None."""


def parameter_column(robot, name: str) -> str:
    """Samples column of the robot parameter ``name``: ``robot_<body>_<field>_<unit>`` with the link's
    name as the body (``links[1].mass`` of the Table 1 robot -> ``robot_link2_mass_kg``)."""
    body, _, fld = name.partition(".")
    if body.startswith("links["):
        i = int(body[6:-1])
        body = _safe(getattr(robot.links[i], "name", f"link{i + 1}"))
    unit = _PARAM_UNITS.get(fld, _SPATIAL_UNITS.get(fld, ""))
    return "_".join(x for x in ("robot", body, _safe(fld), unit) if x)


def _safe(text: str) -> str:
    out = "".join(c if c.isalnum() else "_" for c in str(text)).strip("_").lower()
    return out or "x"


def joint_names(robot) -> tuple[str, ...]:
    """The robot's joint names (``robot.joint_names``), as they appear in column names."""
    return tuple(_safe(j) for j in robot.joint_names)


@dataclass(frozen=True)
class Samples:
    """Drawn cases: one named column per uncertain input (SI units), rows ``start .. start + n``.

    ``columns`` maps a column name to a read-only float array of length ``n``; ``index`` is the
    global case index of every row. Robot-parameter columns hold the perturbed *values*
    (:meth:`theta` builds the parameter matrix); the other columns hold deviations.
    """

    columns: MappingProxyType
    index: np.ndarray
    seed: int
    uncertainty: "Uncertainty"

    @property
    def n(self) -> int:
        return int(self.index.size)

    def __len__(self) -> int:
        return self.n

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.columns)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def get(self, name: str, default: float = 0.0) -> np.ndarray:
        """Column ``name``, or ``default`` for every row when the input is not uncertain."""
        if name in self.columns:
            return self.columns[name]
        return np.full(self.n, float(default))

    def theta(self) -> np.ndarray:
        """Robot parameter vectors, one row per case (n x parameter_count): nominal where not uncertain."""
        u = self.uncertainty
        out = np.tile(np.asarray(u.nominal_theta, float), (self.n, 1))
        for inp in u.inputs:
            if inp.parameter is not None:
                out[:, u.parameter_names.index(inp.parameter)] = self.columns[inp.column]
        return out

    def q_deviation(self, n_joints: int) -> np.ndarray:
        """Joint-angle deviations (n x n_joints, rad): zero where not uncertain."""
        out = np.zeros((self.n, n_joints))
        for inp in self.uncertainty.inputs:
            if inp.joint is not None:
                out[:, inp.joint] = self.columns[inp.column]
        return out

    def slice(self, a: int, b: int) -> "Samples":
        """Rows a..b (positions in this object, not case indices)."""
        cols = {k: _frozen(v[a:b]) for k, v in self.columns.items()}
        return Samples(MappingProxyType(cols), _frozen(self.index[a:b]), self.seed, self.uncertainty)

    def as_dict(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.columns.items()}


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float if a.dtype.kind == "f" else a.dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Uncertainty:
    """The parsed ``uncertain:`` mapping for one robot (:func:`parse`)."""

    inputs: tuple[UncertainInput, ...]
    parameter_names: tuple[str, ...]
    """The robot's parameter names (:meth:`Robot.parameter_names`)."""
    nominal_theta: tuple[float, ...]
    """The robot's parameter values (:meth:`Robot.parameter_values`)."""
    spatial: bool = False
    """A spatial robot: the direction error is a cone angle with a uniform azimuth column
    ``direction_azimuth_rad``; the contact's across offset gets ``contact_across_azimuth_rad``."""
    source: str = "<dict>"
    extra: tuple[str, ...] = field(default=())
    """Extra uniform azimuth columns (spatial), drawn on [0, 2 pi)."""

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(i.column for i in self.inputs) + self.extra

    def has(self, column: str) -> bool:
        return column in self.columns

    @property
    def grid_size(self) -> int:
        """Product of the grid sizes (1 without grids)."""
        return int(np.prod([len(i.dist.values) for i in self.inputs if i.dist.kind == "grid"] or [1]))

    def sample(self, n: int, seed: int, *, start: int = 0) -> Samples:
        """Cases ``start .. start + n - 1`` for ``seed`` (deterministic; see the module docstring)."""
        if not (isinstance(n, (int, np.integer)) and 0 <= n <= MAX_SAMPLE):
            raise ConfigError(self.source, "campaign.cases", f"a number of cases in [0, {MAX_SAMPLE}] per draw", n)
        if not (isinstance(start, (int, np.integer)) and start >= 0):
            raise ValueError(f"start must be a non-negative integer, got {start!r}")
        index = np.arange(start, start + n, dtype=np.int64)
        cols: dict[str, np.ndarray] = {}
        grids = [i for i in self.inputs if i.dist.kind == "grid"]
        # mixed radix over the grids, the first grid fastest
        rest = index % self.grid_size
        for g in grids:
            vals = np.asarray(g.dist.values)
            cols[g.column] = vals[rest % len(vals)]
            rest = rest // len(vals)
        random = [(i.column, i.dist) for i in self.inputs if i.dist.kind != "grid"]
        random += [(c, Distribution("uniform", 0.0, 2 * math.pi)) for c in self.extra]
        if random and n:
            b0, b1 = start // BLOCK, (start + n - 1) // BLOCK
            for col, dist in random:
                cid = zlib.crc32(col.encode())
                parts = [dist.draw(np.random.default_rng([int(seed), b, cid]), BLOCK) for b in range(b0, b1 + 1)]
                cols[col] = np.concatenate(parts)[start - b0 * BLOCK: start - b0 * BLOCK + n]
        elif random:
            for col, _ in random:
                cols[col] = np.zeros(0)
        for inp in self.inputs:
            if inp.parameter is not None:
                nom = self.nominal_theta[self.parameter_names.index(inp.parameter)]
                x = cols[inp.column]
                cols[inp.column] = nom * (1.0 + x) if inp.relative else nom + x
        ordered = {c: _frozen(cols[c]) for c in self.columns}
        return Samples(MappingProxyType(ordered), _frozen(index), int(seed), self)


# ---------------------------------------------------------------------- parsing
def _distribution(node: Node, kind: str | None, unit: str, *, rel_allowed: bool) -> tuple[Distribution, bool]:
    """A distribution mapping; returns it and whether it was given as ``rel``."""
    node.mapping()
    dist = node.child("dist").string(DISTRIBUTIONS)
    rel_node = node.optional("rel")
    rel = None
    if rel_node is not None:
        if not rel_allowed:
            raise ConfigError(node.source, rel_node.key, "no rel here (this input is an absolute deviation "
                              f"in {unit or 'its unit'}; rel applies to robot numbers and *_rel inputs)",
                              rel_node.value)
        rel = rel_node.number("ratio", nonneg=True, hi=10.0)
    num = (lambda nm: node.child(nm).number(kind, unit=unit or None))

    def spread(nm: str) -> float:
        c = node.child(nm)
        x = c.number(kind, unit=unit or None)
        if x < 0:
            raise ConfigError(node.source, c.key, "a non-negative spread", x)
        return x

    def ordered(lo: float, hi: float) -> None:
        if lo > hi:
            raise ConfigError(node.source, node.key, "low <= high", f"low {lo:g} > high {hi:g}")

    if dist == "uniform":
        if rel is not None and not (node.has("low") or node.has("high")):
            d = Distribution("uniform", -rel, rel)
        else:
            lo, hi = num("low"), num("high")
            ordered(lo, hi)
            d = Distribution("uniform", lo, hi)
    elif dist == "normal":
        if rel is not None and not (node.has("sd") or node.has("mean")):
            d = Distribution("normal", mean=0.0, sd=rel)
        else:
            d = Distribution("normal", mean=num("mean") if node.has("mean") else 0.0, sd=spread("sd"))
    elif dist == "truncnormal":
        if rel is not None and not node.has("sd"):
            mean, sd = 0.0, rel
        else:
            mean, sd = (num("mean") if node.has("mean") else 0.0), spread("sd")
        if rel is not None and not (node.has("low") or node.has("high")):
            lo, hi = mean - 2 * sd, mean + 2 * sd
        else:
            lo, hi = num("low"), num("high")
        ordered(lo, hi)
        if lo == hi and sd > 0:
            raise ConfigError(node.source, node.key, "low < high for a truncated normal", f"low = high = {lo:g}")
        if not (lo <= mean <= hi) and sd > 0 and max(abs(lo - mean), abs(hi - mean)) / sd > 30:
            raise ConfigError(node.source, node.key, "a truncation interval within 30 sd of the mean",
                              f"[{lo:g}, {hi:g}] with mean {mean:g}, sd {sd:g}")
        d = Distribution("truncnormal", lo, hi, mean, sd)
    else:  # grid
        if node.has("values"):
            for other in ("low", "high", "n"):
                node.reject(other, "beside values (give values, or low, high and n)")
            vn = node.child("values")
            if not isinstance(vn.value, list) or not vn.value or len(vn.value) > MAX_GRID:
                raise vn.error(f"a list of 1 to {MAX_GRID} numbers")
            vals = vn.number_list(kind, unit=unit or None)
        else:
            npts = node.child("n", 3).integer(lo=1, hi=MAX_GRID)
            if rel is not None and not (node.has("low") or node.has("high")):
                lo, hi = -rel, rel
            else:
                lo, hi = num("low"), num("high")
            ordered(lo, hi)
            vals = tuple(np.linspace(lo, hi, npts).tolist())
        d = Distribution("grid", values=tuple(float(v) for v in vals))
    node.done()
    return d, rel is not None


def _check_rel_positive(node: Node, d: Distribution) -> None:
    lo, _ = d.support()
    if lo <= -1.0:
        raise ConfigError(node.source, node.key, "relative deviations above -1 (the factor 1 + x must stay "
                          "positive; use uniform or truncnormal)", f"{d.kind} reaching {lo:g}")


def parse(node: Node | dict | None, robot, *, source: str = "<dict>", key: str = "uncertain") -> Uncertainty:
    """The ``uncertain:`` mapping ``node`` for ``robot`` (planar :class:`dynamics.robot.Robot` or
    :class:`dynamics.spatial.SpatialRobot`) as an :class:`Uncertainty`.

    Raises
    ------
    ConfigError
        Unknown key or distribution, negative spread, low > high, a relative factor that can
        reach zero, an unknown robot parameter (the message lists some valid names), a ``q_deg``
        list of the wrong length.
    """
    if node is None:
        node = Node({}, source, key)
    elif not isinstance(node, Node):
        node = Node(node, source, key)
    node.mapping()
    spatial = getattr(robot, "kind", "planar") == "spatial"
    names = tuple(robot.parameter_names())
    theta = tuple(float(x) for x in robot.parameter_values())
    inputs: list[UncertainInput] = []
    for k, (col, factor, kind, unit, relative) in SCALARS.items():
        c = node.optional(k)
        if c is None:
            continue
        d, _ = _distribution(c, kind, unit, rel_allowed=relative)
        if k in _POSITIVE_REL or k == "approach_velocity_rel":
            _check_rel_positive(c, d)
        inputs.append(UncertainInput(c.key, col, d.scaled(factor) if factor != 1.0 else d))
    qn = node.optional("q_deg")
    if qn is not None:
        joints = joint_names(robot)
        if isinstance(qn.value, list):
            if len(qn.value) != robot.n:
                raise qn.error(f"one distribution per joint ({robot.n}), or one mapping for every joint",
                               f"a list of {len(qn.value)}")
            items = list(qn.items())
        else:
            items = [qn] * robot.n
        parsed = {}
        for i, it in enumerate(items):
            if it.value is None:
                continue
            if id(it) not in parsed:
                parsed[id(it)] = _distribution(it, "angle", "deg", rel_allowed=False)[0]
            inputs.append(UncertainInput(it.key, f"q_{joints[i]}_rad", parsed[id(it)].scaled(math.pi / 180),
                                         joint=i))
    rn = node.optional("robot")
    if rn is not None:
        rn.mapping()
        for pname in list(rn.value):
            c = rn.child(pname)
            if pname not in names:
                close = [n for n in names if n.split(".")[-1] == str(pname).split(".")[-1]][:4] or list(names[:4])
                raise ConfigError(node.source, c.key, f"a robot parameter name ({', '.join(close)}, ...; "
                                  f"{len(names)} in all, Robot.parameter_names())", pname)
            fld = pname.split(".")[-1]
            d, rel = _distribution(c, None, "", rel_allowed=True)
            nom = theta[names.index(pname)]
            if fld in _POSITIVE_PARAM:
                lo = d.support()[0]
                if (nom * (1 + lo) if rel else nom + lo) <= 0:
                    raise ConfigError(node.source, c.key, "deviations that keep the value positive (use uniform "
                                      "or truncnormal)", f"{d.kind} reaching {nom * (1 + lo) if rel else nom + lo:g}")
            inputs.append(UncertainInput(c.key, parameter_column(robot, pname), d, relative=rel, parameter=pname))
    node.done()
    cols = [i.column for i in inputs]
    dup = next((c for c in cols if cols.count(c) > 1), None)
    if dup is not None:
        raise ConfigError(node.source, node.key, "distinct samples columns", f"two inputs named {dup}")
    extra = ()
    if spatial:
        extra = tuple(c for c, need in (("direction_azimuth_rad", "direction_error_rad"),
                                        ("contact_across_azimuth_rad", "contact_across_m")) if need in cols)
    u = Uncertainty(tuple(inputs), names, theta, spatial, node.source, extra)
    if u.grid_size > MAX_GRID_PRODUCT:
        raise ConfigError(node.source, node.key, f"grids whose product has at most {MAX_GRID_PRODUCT} points",
                          u.grid_size)
    return u
