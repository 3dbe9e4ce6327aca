"""One time-series type for every trajectory: the approach, its re-simulation, the
impact simulation and the time-domain cases of a campaign.

Labels come from the robot (``q_keys``, ``v_keys``, ``actuators``, ``joint_names``), so a
CSV written here has the same column names whichever command wrote it:
``t_s, q_<q key>..., v_<v key>..., tau_<actuator>_<unit>..., reaction_<joint>_<x|y|z>_N...,
phase``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .vocabulary import Phase

_AXES = "xyz"


@dataclass(frozen=True)
class TimeSeries:
    """Samples of a robot's motion.

    Attributes
    ----------
    t : ndarray (N,)
        Time, s.
    q : ndarray (N, nq)
        Generalized coordinates in model order, SI (m, rad; quaternion components for a spatial base).
    v : ndarray (N, nv)
        Generalized velocities, SI (m/s, rad/s).
    q_keys, v_keys : tuple of str
        Column labels of q and v (``robot.q_keys`` / ``robot.v_keys``).
    tau : ndarray (N, na) or None
        Actuator torques and forces (N m or N), ``actuator_keys`` order.
    actuator_keys : tuple of str
        ``robot.actuators[i].key`` for each column of tau.
    reactions : ndarray (N, n_joints, dim) or None
        Joint reaction forces, N, inertial axes (dim 2 planar, 3 spatial).
    joint_names : tuple of str
        Labels of the reaction rows.
    phase : tuple of Phase or None
        Phase of each sample.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_keys: tuple[str, ...]
    v_keys: tuple[str, ...]
    tau: np.ndarray | None = None
    actuator_keys: tuple[str, ...] = ()
    reactions: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()
    phase: tuple[Phase, ...] | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t)
        for name, a, labels in (("q", self.q, self.q_keys), ("v", self.v, self.v_keys),
                                ("tau", self.tau, self.actuator_keys)):
            if a is None:
                continue
            if a.ndim != 2 or a.shape != (n, len(labels)):
                raise ValueError(f"TimeSeries.{name}: expected shape ({n}, {len(labels)}), got {a.shape}")
        if self.reactions is not None and self.reactions.shape[:2] != (n, len(self.joint_names)):
            raise ValueError(f"TimeSeries.reactions: expected shape ({n}, {len(self.joint_names)}, dim), "
                             f"got {self.reactions.shape}")
        if self.phase is not None and len(self.phase) != n:
            raise ValueError(f"TimeSeries.phase: expected {n} entries, got {len(self.phase)}")

    @classmethod
    def of(cls, robot, t, q, v, tau=None, reactions=None, phase=None, **meta) -> "TimeSeries":
        """A series labelled by ``robot`` (rows are samples)."""
        tau = None if tau is None else np.asarray(tau, float)
        react = None if reactions is None else np.asarray(reactions, float)
        ph = None if phase is None else tuple(Phase(p) for p in phase)
        return cls(np.asarray(t, float), np.asarray(q, float), np.asarray(v, float), robot.q_keys, robot.v_keys,
                   tau, tuple(a.key for a in robot.actuators) if tau is not None else (), react,
                   robot.joint_names if react is not None else (), ph, dict(meta))

    # ------------------------------------------------------------------ columns
    def columns(self) -> dict[str, np.ndarray]:
        """Every column by its label, in CSV order (phase excluded)."""
        cols = {"t_s": self.t}
        cols.update({f"q_{k}": self.q[:, i] for i, k in enumerate(self.q_keys)})
        cols.update({f"v_{k}": self.v[:, i] for i, k in enumerate(self.v_keys)})
        if self.tau is not None:
            cols.update({f"tau_{k}": self.tau[:, i] for i, k in enumerate(self.actuator_keys)})
        if self.reactions is not None:
            for j, name in enumerate(self.joint_names):
                for d in range(self.reactions.shape[2]):
                    cols[f"reaction_{name}_{_AXES[d]}_N"] = self.reactions[:, j, d]
        return cols

    def to_dict(self) -> dict:
        """JSON form: every column as a list, plus ``phase`` when known."""
        out = {k: v.tolist() for k, v in self.columns().items()}
        if self.phase is not None:
            out["phase"] = [p.value for p in self.phase]
        return out

    def to_csv(self, path: str | Path, fmt: str = "%.12g") -> Path:
        """Write the series as CSV (one header row of labels, one row per sample)."""
        from .outputs import atomic_write_text  # noqa: PLC0415

        cols = self.columns()
        header = list(cols)
        if self.phase is not None:
            header.append("phase")
        rows = [",".join(header)]
        data = np.column_stack(list(cols.values()))
        for i, row in enumerate(data):
            cells = [fmt % x for x in row]
            if self.phase is not None:
                cells.append(self.phase[i].value)
            rows.append(",".join(cells))
        return atomic_write_text(Path(path), "\n".join(rows) + "\n")

    @classmethod
    def from_csv(cls, path: str | Path, robot) -> "TimeSeries":
        """Read a CSV written by :meth:`to_csv` for ``robot`` (ValueError naming a missing column)."""
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        if not rows:
            raise ValueError(f"{path}: empty time series")
        header, body = rows[0], rows[1:]
        idx = {h: i for i, h in enumerate(header)}

        def take(labels):
            missing = [lab for lab in labels if lab not in idx]
            if missing:
                raise ValueError(f"{path}: expected column {missing[0]!r} (robot {robot.name!r}), "
                                 f"got columns {', '.join(header[:6])}, ...")
            return np.array([[float(r[idx[lab]]) for lab in labels] for r in body]).reshape(len(body), len(labels))

        t = take(["t_s"])[:, 0]
        q = take([f"q_{k}" for k in robot.q_keys])
        v = take([f"v_{k}" for k in robot.v_keys])
        tau_labels = [f"tau_{a.key}" for a in robot.actuators]
        tau = take(tau_labels) if all(lab in idx for lab in tau_labels) and tau_labels else None
        react = None
        dim = 3 if getattr(robot, "kind", "planar") == "spatial" else 2
        r_labels = [f"reaction_{j}_{_AXES[d]}_N" for j in robot.joint_names for d in range(dim)]
        if r_labels and all(lab in idx for lab in r_labels):
            react = take(r_labels).reshape(len(body), robot.n, dim)
        phase = [r[idx["phase"]] for r in body] if "phase" in idx else None
        return cls.of(robot, t, q, v, tau, react, phase)

    def __len__(self) -> int:
        return len(self.t)
