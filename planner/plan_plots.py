"""Figures of a plan (``preimpact plan --plot DIR``): the impact pose, the trajectories, the torques.

Headless: the Agg backend is selected before pyplot is imported.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .outputs import save_figure  # noqa: E402
from .problem import PlanProblem  # noqa: E402


def _draw_robot(ax, mb, robot, q, *, color="C0", alpha=1.0, label=None, marks=True):
    """Base outline, links, joints, CMs and CoPs of ``robot`` at ``q``."""
    fk = mb.fk(q)
    joints = np.array(fk[0]).reshape(2, robot.n, order="F")
    cms = np.array(fk[1]).reshape(2, robot.n + 1, order="F")
    tool = np.array(fk[3]).ravel()
    th = float(q[2])
    c, s = math.cos(th), math.sin(th)
    R = np.array([[c, -s], [s, c]])
    half = max(abs(robot.base.mount[0]), abs(robot.base.mount[1]), 0.3)
    box = np.array([[-half, -half], [half, -half], [half, half], [-half, half], [-half, -half]]).T
    pts = R @ box + np.asarray(q[0:2]).reshape(2, 1)
    ax.plot(pts[0], pts[1], color=color, alpha=alpha, lw=1.2, label=label)
    chain = np.column_stack([np.asarray(q[0:2]), joints, tool])
    ax.plot(chain[0, 1:], chain[1, 1:], "-", color=color, alpha=alpha, lw=3)
    ax.plot(joints[0], joints[1], "o", color=color, alpha=alpha, mfc="white", ms=7)
    if not marks:
        return
    ax.plot(cms[0], cms[1], "+", color="k", ms=8, label="CMs" if label else None)
    cops = []
    for k, link in enumerate(robot.links, start=1):
        r = np.array(mb.point(k)(q, [link.l_cop * math.cos(link.cm_angle), link.l_cop * math.sin(link.cm_angle)])[0])
        cops.append(r.ravel())
    cops = np.array(cops).T
    ax.plot(cops[0], cops[1], "D", color="C3", ms=6, mfc="none", label="CoPs" if label else None)


def plot_pose(result, problem: PlanProblem, path: Path, mb) -> Path:
    """The robot at the impact pose (and at t = 0), the target, its normal, the contact point and the CoPs."""
    pose = result.pose
    fig, ax = plt.subplots(figsize=(6.5, 6))
    _draw_robot(ax, mb, problem.robot, np.asarray(problem.state.q), color="0.6", alpha=0.6, marks=False)
    robust = result.get("robust")
    robust_pose = robust.pose if robust is not None and robust.success else None
    _draw_robot(ax, mb, problem.robot, np.asarray(pose.q), color="C0",
                label="impact pose" if robust_pose is None else "nominal impact pose (stage 1)")
    if robust_pose is not None:  # the pose stage 2 approaches (README "Robust plans")
        _draw_robot(ax, mb, problem.robot, np.asarray(robust_pose.q), color="C4")
        ax.plot([], [], color="C4", lw=3, label=f"robust impact pose (s = {robust_pose.s:.4f} m)")
    from .pose import contact_time  # noqa: PLC0415

    tgt = np.asarray(problem.target.point_at(contact_time(problem)))  # where the target is at contact
    nrm = np.asarray(problem.target.normal)
    tan = np.array([-nrm[1], nrm[0]])
    # A short patch of the target surface: the contact is local (an edge or a fitting of the target).
    surf = np.array([tgt - 0.15 * tan, tgt + 0.15 * tan]).T
    ax.fill(*np.column_stack([surf, surf[:, ::-1] - 0.12 * nrm.reshape(2, 1)]), color="0.8", zorder=0,
            label="target")
    ax.plot(surf[0], surf[1], color="k", lw=1, zorder=0)
    ax.annotate("", xy=tgt + 0.35 * nrm, xytext=tgt, arrowprops=dict(arrowstyle="->", color="C2", lw=2))
    ax.text(*(tgt + 0.38 * nrm), "normal", color="C2")
    ax.plot(*np.asarray(pose.contact_point).ravel(), "x", color="C1", ms=10, mew=2, label="contact point")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    om = ", ".join(f"{j} {w:.2g}" for j, w in zip(problem.robot.joint_names, np.ravel(pose.omega)))
    ax.set_title(f"impact pose: contact at {pose.s:.4f} m (CoP {problem.robot.links[-1].l_cop:.4f} m), Omega~ {om}",
                 fontsize=9)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_trajectories(ap, path: Path) -> Path:
    """Joint angles and base pose over the approach, with their rates (labels: the robot's names)."""
    robot = ap.robot
    t = np.asarray(ap["t"]).ravel()
    q = np.atleast_2d(np.asarray(ap["q"]))
    v = np.atleast_2d(np.asarray(ap["v"]))
    qn, vn = robot.q_names, robot.v_names
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for i, unit in enumerate(robot.q_units):
        ax = axes[0, 0] if unit == "m" else axes[0, 1]
        ax.plot(t, q[i] if unit == "m" else np.degrees(q[i]), label=qn[i])
    axes[0, 0].set_ylabel("base CM (m)")
    axes[0, 1].set_ylabel("angle (deg)")
    for i, unit in enumerate(robot.v_units):
        ax = axes[1, 0] if unit == "m_s" else axes[1, 1]
        ax.plot(t, v[i] if unit == "m_s" else np.degrees(v[i]), label=vn[i])
    axes[1, 0].set_ylabel("base CM velocity (m/s)")
    axes[1, 1].set_ylabel("rate (deg/s)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("approach trajectory")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_torques(ap, path: Path) -> Path:
    """Piecewise-constant actuator torques (N m) and forces (N) over the approach."""
    t = np.asarray(ap["t"]).ravel()
    tau = np.atleast_2d(np.asarray(ap["tau"]))
    acts = ap.robot.actuators
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, act in enumerate(acts):
        unit = "N m" if act.unit == "Nm" else act.unit
        ax.step(t[: tau.shape[1] + 1], np.append(tau[i], tau[i, -1]), where="post", label=f"{act.name} ({unit})")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("torque (N m) or force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("actuator torques")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_plan(result, problem: PlanProblem, out_dir) -> list[Path]:
    """Write impact_pose.png and, when stage 2 ran, trajectory.png and torques.png into ``out_dir``."""
    from .pose import numeric_multibody  # noqa: PLC0415

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mb = numeric_multibody(problem)
    paths = [plot_pose(result, problem, out / "impact_pose.png", mb)]
    ap = result.approach
    if ap is not None and ap.get("t") is not None:
        paths.append(plot_trajectories(ap, out / "trajectory.png"))
        if ap.get("tau") is not None:
            paths.append(plot_torques(ap, out / "torques.png"))
    return paths


#: Frames of the ``plan --animate`` animation (the approach subsampled evenly in time).
ANIMATION_FRAMES = 200


def animate_plan_result(result, problem: PlanProblem, directory, *, max_frames: int | None = None) -> list[Path]:
    """``preimpact plan --animate DIR``: the approach (its re-simulation on the dense grid when
    there is one, else the planned nodes) with the moving target point, and the impact line of
    the planned impulse (``impact.impulse_Ns`` x the target normal, on the robot) at the contact
    point on the last frames, as ``DIR/approach.gif`` (and ``.mp4`` with ffmpeg)
    (:func:`planner.animation.animate_plan`). Nothing is written without an approach."""
    from .animation import animate_plan  # noqa: PLC0415

    ap = result.get("approach")
    if ap is None or ap.get("t") is None:
        return []
    sim = ap.get("resim")
    series = sim.trajectory if sim is not None and sim.get("trajectory") is not None else ap.trajectory
    tg = problem.target
    t = np.asarray(series.t, float)
    target = {"position": np.asarray(tg.point, float)[None, :] + t[:, None] * np.asarray(tg.velocity, float)[None, :]}
    point = sim.contact_point if sim is not None and sim.get("contact_point") is not None else ap.contact_point
    impulse = problem.impact.impulse * np.asarray(tg.normal, float)
    return animate_plan(problem.robot, series, directory, impact={"point": np.asarray(point, float).ravel(),
                                                                  "impulse": impulse},
                        target=target, max_frames=ANIMATION_FRAMES if max_frames is None else max_frames)
