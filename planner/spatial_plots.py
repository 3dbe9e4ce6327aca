"""Plots of ``preimpact analyze --plot DIR`` for a spatial robot (PNG, headless).

* ``pose_3d.png``: the pose (base, joints, links, tool) in 3-D, the impact point with
  the line of the impulse through it, and the reaction impulse force at every joint
  as an arrow (scaled to the impulse);
* ``ratio_map.png``: the reaction ratio max_i |F_i| / |P| over the last link's contact
  capsule (station along the segment x angle around it; a curve along the segment when
  the radius is 0), same impulse direction and joint modes, the least marked. The
  values come from one mapped call (:func:`planner.spatial_analysis.evaluate_spatial`).
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .analysis_plots import save_plot  # noqa: E402
from .spatial_analysis import SpatialAnalysisResult  # noqa: E402
from dynamics.errors import PreimpactError  # noqa: E402


def pose_3d(result: SpatialAnalysisResult, path: Path) -> Path:
    pose = result.pose
    o = np.asarray(pose["origins"])
    chain = np.column_stack([o, np.asarray(pose["tool"]).reshape(3, 1)])
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*chain, "-o", color="0.3", lw=2, ms=4, label="links (joint to joint)")
    ax.scatter(*np.asarray(pose["cms"])[:, :1], s=120, color="0.6", label="base CM")
    span = float(np.ptp(chain, axis=1).max()) or 1.0
    C, u = result.point, result.impulse / result.impulse_norm
    line = np.column_stack([C - 0.4 * span * u, C + 0.2 * span * u])
    ax.plot(*line, "--", color="tab:red", lw=1)
    ax.quiver(*(C - 0.25 * span * u), *(0.25 * span * u), color="tab:red", label=f"impulse {result.impulse_norm:.3g} N s")
    scale = 0.25 * span / result.impulse_norm
    for i in range(result.robot.n):
        F = result.N[:, i]
        ax.quiver(*o[:, i + 1], *(scale * F), color="tab:blue", label="joint reaction force" if i == 0 else None)
        ax.text(*o[:, i + 1], f" {i + 1}: {result.omega[i]:.2f}", fontsize=7)
    # A cube around everything drawn: equal axes, so a flat pose is not stretched by round-off.
    pts = np.column_stack([chain, line])
    centre, half = pts.mean(axis=1), 0.55 * float(np.ptp(pts, axis=1).max())
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{result.robot.name}: impact on link {result.input.link}, |F_i|/|P| at the joints")
    ax.legend(fontsize=7, loc="upper left")
    return save_plot(fig, path)


def ratio_map(result: SpatialAnalysisResult, path: Path) -> Path:
    n_u, n_w = result.input.grid
    link = result.robot.links[-1]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    a, b = (np.asarray(x) for x in link.contact_segment)
    length = float(np.linalg.norm(b - a))
    s = np.linspace(0.0, length, n_u)
    r = result.grid_ratio
    if link.contact_radius > 0:
        img = ax.imshow(r.reshape(n_w, n_u), origin="lower", aspect="auto", extent=(0, length, 0, 360), cmap="viridis")
        fig.colorbar(img, ax=ax, label="max |F_i| / |P|")
        ax.set_ylabel("angle around the segment (deg)")
        j = int(np.nanargmin(r))
        ax.plot(s[j % n_u], 360.0 * (j // n_u) / n_w, "r*", ms=12, label=f"least {result.best_ratio:.3f}")
    else:
        ax.plot(s, r, "-")
        j = int(np.nanargmin(r))
        ax.plot(s[j], r[j], "r*", ms=12, label=f"least {result.best_ratio:.3f}")
        ax.set_ylabel("max |F_i| / |P|")
    ax.set_xlabel(f"station along link {result.robot.n}'s contact segment (m)")
    ax.set_title("reaction ratio over impact points of the last link (same impulse, same joints)")
    ax.legend(fontsize=8)
    return save_plot(fig, path)


def write_spatial_plots(result: SpatialAnalysisResult, outdir: Path) -> list[Path]:
    """Write both plots into ``outdir`` (created if missing); returns the paths."""
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PreimpactError(f"--plot: cannot create the directory {str(outdir)!r} ({exc.strerror})") from None
    return [pose_3d(result, outdir / "pose_3d.png"), ratio_map(result, outdir / "ratio_map.png")]
