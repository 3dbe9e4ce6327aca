"""Animations of an approach and an impact (``simulate --animate DIR``; the planner calls
:func:`animate_plan`).

matplotlib's ``FuncAnimation`` draws, frame by frame, the base (a square or a box of the size
that gives its inertia), the links as lines through the joints to the tool point, the target
(a sphere or box for a spatial contact; its trajectory otherwise), the impact line (the force
on the struck point, while it acts) and an arrow per joint along its reaction force. Planar
robots are drawn in the plane, spatial ones with mplot3d. Every animation is written as a GIF
(Pillow, which matplotlib depends on) and also as an MP4 when ffmpeg is installed.

The frame count is bounded (:data:`MAX_FRAMES`): a run of many samples is subsampled to
``max_frames`` frames evenly in time, always keeping the first impact sample.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from dynamics.errors import ConfigError

#: Largest frame count an animation may have (memory and time grow with it).
MAX_FRAMES = 1000
#: Default frames per second.
FPS = 20


def _frames(t: np.ndarray, phase, max_frames: int) -> np.ndarray:
    """Indices of at most ``max_frames`` samples, evenly spaced in time, with the first impact sample."""
    n = len(t)
    if n <= max_frames:
        return np.arange(n)
    targets = np.linspace(t[0], t[-1], max_frames)
    idx = np.unique(np.clip(np.searchsorted(t, targets), 0, n - 1))
    if phase is not None:
        imp = [i for i, p in enumerate(phase) if str(getattr(p, "value", p)) in ("impact", "1")]
        if imp and imp[0] not in idx:
            idx[np.argmin(np.abs(idx - imp[0]))] = imp[0]
            idx = np.unique(idx)
    return idx


def _spatial_geometry(robot, q: np.ndarray):
    """Per frame: the chain's points (base origin, joints, tool; N x (n+2) x 3) and the base rotation."""
    from dynamics.spatial.multibody import parametric  # noqa: PLC0415

    N, n = q.shape[0], robot.n
    th = np.tile(np.reshape(robot.parameter_values(), (-1, 1)), (1, N))
    out = parametric(robot).fk.map(N)(q=q.T, theta=th)
    org = np.asarray(out["origins"]).reshape(3, N, n + 1).transpose(1, 2, 0)
    R0 = np.asarray(out["R"]).reshape(3, N, 3 * (n + 1)).transpose(1, 0, 2)[:, :, 0:3]
    tool = np.asarray(out["tool"]).T
    return np.concatenate([org, tool[:, None, :]], axis=1), R0


def _planar_geometry(robot, q: np.ndarray):
    """Per frame: the chain's points (base CM, joints, tool; N x (n+2) x 2) and the base angle."""
    from dynamics.multibody import Multibody  # noqa: PLC0415

    N, n = q.shape[0], robot.n
    out = Multibody(robot).fk.map(N)(q.T)
    joints = np.asarray(out[0]).reshape(2, N, n).transpose(1, 2, 0)
    tool = np.asarray(out[3]).T
    return np.concatenate([q[:, None, 0:2], joints, tool[:, None, :]], axis=1), q[:, 2]


def _base_half_size(robot) -> float:
    b = robot.base
    I = np.asarray(b.inertia, float)
    Iavg = float(np.trace(I) / 3) if I.ndim == 2 else float(I)
    return 0.5 * math.sqrt(6 * Iavg / b.mass)


def _box_edges(center, R, half):
    s = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * np.asarray(half, float)
    corners = center + s @ np.asarray(R).T
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return corners, edges


def animate_series(robot, series, path, *, target=None, impact=None, reactions=None, fps: int = FPS,
                   max_frames: int = 200, title: str = "") -> list[Path]:
    """Write an animation of ``series`` (a :class:`planner.series.TimeSeries` of ``robot``).

    Parameters
    ----------
    robot : Robot or SpatialRobot
    series : TimeSeries
    path : str or Path
        Output file; ``.gif`` is written (and ``.mp4`` beside it when ffmpeg is installed).
    target : dict, optional
        ``position`` (N x dim, m) of the target CM per sample; spatial contact: ``quaternion``
        (N x 4), ``shape`` (``sphere`` | ``box``), ``radius`` or ``half_extents`` (m).
    impact : dict, optional
        ``point`` (N x dim, m, world) and ``force`` (N x dim, N): the impact line while the force acts.
    reactions : ndarray, optional
        (N, n, dim) joint reaction forces, N (default: ``series.reactions``).
    fps, max_frames : int
        Frames per second, and the frame count (1..:data:`MAX_FRAMES`).

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter  # noqa: PLC0415

    if not (isinstance(max_frames, int) and 1 <= max_frames <= MAX_FRAMES):
        raise ConfigError("<animation>", "max_frames", f"a frame count in 1..{MAX_FRAMES}", max_frames)
    if not (isinstance(fps, int) and 1 <= fps <= 60):
        raise ConfigError("<animation>", "fps", "1..60 frames per second", fps)
    path = Path(path).with_suffix(".gif")
    path.parent.mkdir(parents=True, exist_ok=True)
    spatial = getattr(robot, "kind", "planar") == "spatial"
    t = np.asarray(series.t)
    idx = _frames(t, series.phase, max_frames)
    q = np.asarray(series.q)[idx]
    react = series.reactions if reactions is None else reactions
    react = None if react is None else np.asarray(react)[idx]
    if spatial:
        chain, R0 = _spatial_geometry(robot, q)
    else:
        chain, th0 = _planar_geometry(robot, q)
    dim = chain.shape[2]
    pts = [chain.reshape(-1, dim)]
    tpos = None
    if target is not None and target.get("position") is not None:
        tpos = np.asarray(target["position"], float)[idx]
        pts.append(tpos)
    ipt = ifc = None
    if impact is not None and impact.get("point") is not None:
        ipt, ifc = np.asarray(impact["point"], float)[idx], np.asarray(impact["force"], float)[idx]
        pts.append(ipt)
    allp = np.vstack(pts)
    hb = _base_half_size(robot)
    lo, hi = allp.min(axis=0) - hb, allp.max(axis=0) + hb
    span = float((hi - lo).max())
    mid = 0.5 * (lo + hi)
    fscale = 0.25 * span / max(1e-12, float(np.nanmax(np.linalg.norm(ifc, axis=1))) if ifc is not None else 1.0)
    rscale = (0.25 * span / max(1e-12, float(np.nanmax(np.linalg.norm(react, axis=2)))) if react is not None
              and np.nanmax(np.abs(react)) > 0 else 0.0)
    fig = plt.figure(figsize=(6.4, 5.4), dpi=80)
    ax = fig.add_subplot(111, projection="3d") if spatial else fig.add_subplot(111)
    phase = series.phase

    def lim():
        if spatial:
            for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
                setter(c - span / 2, c + span / 2)
            ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
        else:
            ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
            ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)")

    def draw(f):
        ax.cla()
        lim()
        c = chain[f]
        i = idx[f]
        ph = getattr(phase[i], "value", phase[i]) if phase is not None else ""
        ax.set_title(f"{title} t = {t[i]:.4f} s {ph}".strip(), fontsize=9)
        if spatial:
            corners, edges = _box_edges(c[0], R0[f], (hb, hb, hb))
            for a, b in edges:
                ax.plot(*zip(corners[a], corners[b]), color="0.5", lw=0.8)
            ax.plot(c[:, 0], c[:, 1], c[:, 2], "-o", color="tab:blue", lw=2.5, ms=3)
        else:
            R = np.array([[math.cos(th0[f]), -math.sin(th0[f])], [math.sin(th0[f]), math.cos(th0[f])]])
            sq = c[0] + np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * hb @ R.T
            ax.plot(sq[:, 0], sq[:, 1], color="0.5", lw=1)
            ax.plot(c[:, 0], c[:, 1], "-o", color="tab:blue", lw=2.5, ms=3)
        if tpos is not None:
            _draw_target(ax, target, tpos[f], f, idx, spatial)
        if ipt is not None and np.linalg.norm(ifc[f]) > 0:
            a, b = ipt[f], ipt[f] - ifc[f] * fscale
            ax.plot(*zip(b, a), color="tab:red", lw=2)
            ax.plot(*[[x] for x in a], "o", color="tab:red", ms=4)
        if react is not None and rscale > 0:
            for j in range(react.shape[1]):
                a = c[j + 1]
                b = a + react[f, j, :dim] * rscale
                ax.plot(*zip(a, b), color="tab:green", lw=1.5)
        return []

    anim = FuncAnimation(fig, draw, frames=len(idx), interval=1000 / fps, blit=False)
    written = []
    anim.save(str(path), writer=PillowWriter(fps=fps))
    written.append(path)
    if shutil.which("ffmpeg"):
        mp4 = path.with_suffix(".mp4")
        anim.save(str(mp4), writer=FFMpegWriter(fps=fps))
        written.append(mp4)
    plt.close(fig)
    return written


def _draw_target(ax, target, pos, f, idx, spatial):
    shape = target.get("shape", "point")
    if spatial and shape == "sphere":
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
        r = float(target["radius"])
        ax.plot_wireframe(pos[0] + r * np.cos(u) * np.sin(v), pos[1] + r * np.sin(u) * np.sin(v),
                          pos[2] + r * np.cos(v), color="tab:orange", lw=0.5)
    elif spatial and shape == "box":
        from .spatial_simulation import _rotation  # noqa: PLC0415

        quat = np.asarray(target["quaternion"], float)[idx][f]
        corners, edges = _box_edges(pos, _rotation(quat), target["half_extents"])
        for a, b in edges:
            ax.plot(*zip(corners[a], corners[b]), color="tab:orange", lw=1)
    else:
        ax.plot(*[[x] for x in pos], "s", color="tab:orange", ms=8)


def animate_run(robot, res, sc, directory, name: str) -> Path:
    """Animate one simulation run (planar or spatial) into ``directory``/``<name>.gif``."""
    spatial = getattr(robot, "kind", "planar") == "spatial"
    series = res.series
    target = None
    if res.get("target") is not None:
        tg = sc.impact
        tx = np.asarray(res.target)
        target = {"position": (tx[0:3] if spatial else tx[0:2]).T}
        if spatial:
            target.update(quaternion=tx[3:7].T, shape=tg.shape, radius=tg.radius, half_extents=tg.half_extents)
    impact = {"point": np.asarray(res.point).T, "force": np.asarray(res.F).T}
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)
    return animate_series(robot, series, Path(directory) / f"{safe}.gif", target=target, impact=impact,
                          title=f"{robot.name} {name}")[0]


def animate_plan(robot, approach, directory, *, impact=None, name: str = "approach", target=None,
                 max_frames: int = 200) -> list[Path]:
    """Animate a plan's approach (:class:`planner.series.TimeSeries`) and, when given, the impact
    at its end: ``impact`` = {``point``: world point (m), ``impulse``: impulse vector (N s)}, drawn
    as the impact line on the last frames; ``target`` = {``position``: (N x dim) target point per
    sample of ``approach``} (optional), ``max_frames`` as :func:`animate_series`."""
    imp = None
    if impact is not None:
        n = len(approach.t)
        pt = np.tile(np.asarray(impact["point"], float), (n, 1))
        force = np.zeros_like(pt)
        force[-max(1, n // 10):] = np.asarray(impact["impulse"], float)
        imp = {"point": pt, "force": force}
    return animate_series(robot, approach, Path(directory) / f"{name}.gif", impact=imp, target=target,
                          max_frames=max_frames, title=f"{robot.name} {name}")
