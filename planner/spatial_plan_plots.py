"""Figures and animations of ``preimpact plan --plot DIR / --animate DIR`` for a spatial robot.

``trajectory.png`` and ``torques.png`` are the planar plan's figures (:mod:`planner.plan_plots`:
coordinates and rates labelled by the robot's names, piecewise-constant actuator torques);
``attitude.png`` the base attitude (roll, pitch, yaw of the base quaternion, deg) over the approach;
``clearance.png`` the least signed distance of each collision pair group over the approach (the
constrained samples only) against the required clearance; ``impact_pose.png`` the 3-D pose
(:func:`planner.spatial_plots.pose_3d`'s drawing). ``--animate`` writes ``approach.gif`` (the approach,
the target point and, on the last frames, the impact line) and ``impact_<controller>.gif`` (the
simulation check: the impact line and the joint reaction arrows of the IC2 run).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult

from .outputs import save_figure


def _approach_view(res) -> OptimizeResult:
    """The approach with its robot attached, as planner.plan_plots reads it."""
    ap = res.approach
    return OptimizeResult(robot=res.robot, t=np.asarray(ap.t), q=np.asarray(ap.q), v=np.asarray(ap.v),
                          tau=np.asarray(ap.tau))


def _rpy(quat) -> np.ndarray:
    x, y, z, w = np.asarray(quat, float) / np.linalg.norm(quat)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees([roll, pitch, yaw])


def plot_attitude(res, path: Path) -> Path:
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ap = res.approach
    t = np.asarray(ap.t)
    rpy = np.array([_rpy(q) for q in np.asarray(ap.q)[3:7].T])
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate(("roll", "pitch", "yaw")):
        ax.plot(t, rpy[:, i], label=f"base {name}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("base attitude (deg, roll-pitch-yaw of base_qx..base_qw)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("base attitude over the approach")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_clearance(res, ap_problem, path: Path) -> Path | None:
    import matplotlib.pyplot as plt  # noqa: PLC0415

    col = ap_problem.collision
    if col is None or not col.size:
        return None
    ap = res.approach
    robot = res.robot
    t = np.asarray(ap.t)
    D = col.distances(robot, t, np.asarray(ap.q), ap_problem)
    D = np.where(col.exempt_mask(robot, t, ap_problem), np.nan, D)
    names = col.pair_names(robot)
    groups: dict[str, list[int]] = {}
    for r, (kind, _i, _j) in enumerate(col.pairs):
        groups.setdefault(kind, []).append(r)
    fig, ax = plt.subplots(figsize=(8, 4))
    for kind, rows in groups.items():
        with np.errstate(all="ignore"):
            ax.plot(t, np.nanmin(D[rows], axis=0), label=f"least {kind} pair")
    k = np.unravel_index(int(np.nanargmin(D)), D.shape)
    ax.plot([t[k[1]]], [D[k]], "ko", label=f"minimum: {names[k[0]]}")
    ax.axhline(col.clearance, color="r", ls="--", label=f"required {col.clearance:g} m")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("signed distance (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("clearance over the approach (constrained pairs)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_pose(res, path: Path) -> Path:
    """The robot at t = 0 (grey) and at the impact pose, the target point, its normal and the impulse."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from .spatial_pose import _numeric_mb  # noqa: PLC0415

    robot = res.robot
    mb = _numeric_mb(robot)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    qs = [(np.asarray(res.approach.q)[:, 0] if res.approach is not None else None, "0.6", "t = 0"),
          (np.asarray(res.pose.q), "C0", "impact pose")]
    pts = []
    for q, color, label in qs:
        if q is None:
            continue
        o = np.array(mb.fk(q)[1])
        ax.plot(o[0], o[1], o[2], "-o", color=color, label=label, ms=3)
        pts.append(o)
    c = np.asarray(res.pose.check["contact_point"])
    d = np.asarray(res.pose.direction)
    ax.scatter(*c, color="r", s=30, label="contact point")
    L = 0.3
    ax.plot(*np.c_[c, c + L * d], color="r", label="impulse direction")
    pts = np.hstack(pts + [c[:, None]])
    mid, half = pts.mean(axis=1), max(float(np.ptp(pts, axis=1).max()) / 2, 0.2)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title(f"{robot.name}: impact pose")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_spatial_plan(res, out_dir) -> list[Path]:
    """Write the figures of a spatial plan into ``out_dir`` (module docstring); returns the paths."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use(matplotlib.get_backend() or "Agg")
    from .plan_plots import plot_torques, plot_trajectories  # noqa: PLC0415

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [plot_pose(res, out / "impact_pose.png")]
    if res.approach is None:
        return paths
    view = _approach_view(res)
    paths += [plot_trajectories(view, out / "trajectory.png"), plot_torques(view, out / "torques.png"),
              plot_attitude(res, out / "attitude.png")]
    p = plot_clearance(res, res.approach_problem, out / "clearance.png")
    if p is not None:
        paths.append(p)
    return paths


def animate_spatial_plan(res, out_dir, *, max_frames: int = 80) -> list[Path]:
    """``approach.gif`` and, when the simulation check ran, ``impact_<controller>.gif`` in ``out_dir``."""
    from .animation import animate_series  # noqa: PLC0415

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    robot = res.robot
    ap = res.approach
    if ap is None:
        return paths
    series = ap.trajectory
    n = len(series.t)
    t = np.asarray(series.t)
    tgt = np.asarray(ap.target_point_m, float)
    # the target point moves at the target's velocity: back from its position at T
    vel = np.asarray(res.approach_problem.target.velocity, float)
    pos = tgt[None, :] + (t - t[-1])[:, None] * vel[None, :]
    target = {"position": pos, "quaternion": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), "shape": "sphere",
              "radius": 0.02}
    pt = np.tile(np.asarray(ap.contact_point_m, float), (n, 1))
    force = np.zeros_like(pt)
    force[-max(1, n // 10):] = res.pose.impulse * np.asarray(res.pose.direction, float)
    paths += animate_series(robot, series, out / "approach.gif", target=target, impact={"point": pt, "force": force},
                            max_frames=max_frames, title=f"{robot.name} approach")
    chk = res.get("verification")
    if chk is not None and chk.get("run") is not None:
        run = chk.run   # the impact line and the joint reaction arrows (run.series.reactions) of the IC2 run
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in chk.controller)
        paths += animate_series(robot, run.series, out / f"impact_{safe}.gif",
                                impact={"point": np.asarray(run.point).T, "force": np.asarray(run.F).T},
                                max_frames=max_frames, title=f"{robot.name} impact ({chk.controller})")
    return paths

