"""Plots of ``preimpact analyze --plot DIR`` (PNG, headless).

* ``sensitivity.png``: Fig. 4, dOmega~/dphi against phi for several C_ID and
  dOmega~/dC_ID against C_ID for several phi (eq. 7, by AD), the analysed
  impact marked;
* ``feasible_region.png``: Figs. 5 and 6 for the chosen Omega~ bound W: the
  admissible (C_ID, phi) region of the corrected eq. (39), and Omega~ against
  C_ID with lines of constant phi, the analysed impact marked with both its
  eq. (7) and exact multibody values;
* ``omega_heatmap.png``: the exact multibody Omega~ at every joint over the
  impact location along the last link's joint-to-CM line x the impact angle,
  for the file's robot, configuration and joint modes, the CoP marked; the
  dashed line is the bound W of the exact value, the dotted one eq. (7)'s.
  Evaluated with the parametric ``Multibody.impact_scan(...).map(N)``: one call for the grid.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dynamics import percussion  # noqa: E402
from dynamics.errors import PreimpactError  # noqa: E402
from dynamics.multibody import parametric  # noqa: E402

from .analysis import AnalysisResult  # noqa: E402
from .outputs import save_figure  # noqa: E402


def _folded_phi_deg(phi: float) -> float:
    """The impact angle as the paper draws it, in [0, 180] deg (eq. 7 depends on sin^2, cos^2 only)."""
    return abs(math.degrees(math.atan2(math.sin(phi), math.cos(phi))))


def sensitivity(result: AnalysisResult, path: Path) -> Path:
    """Fig. 4 curves with the analysed impact's (C_ID, phi) marked."""
    phi_deg = np.linspace(0.0, 180.0, 361)
    c_ids = [0.0, 0.5, 0.8, 0.95, 1.0]           # C_ID and 2 - C_ID give the same curve (eq. 7)
    phis = [30.0, 50.0, 70.0, 80.0, 90.0]
    c_grid = np.linspace(0.0, 2.0, 201)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for c in c_ids:
        ax1.plot(phi_deg, percussion.d_omega_d_phi(np.full_like(phi_deg, c), np.radians(phi_deg)), label=f"C_ID = {c:g} or {2 - c:g}")
    for p in phis:
        ax2.plot(c_grid, percussion.d_omega_d_cid(c_grid, np.full_like(c_grid, math.radians(p))), label=f"phi = {p:g} deg")
    c_now, phi_now = result.c_id, _folded_phi_deg(result.phi)
    if math.isfinite(c_now):
        ax1.plot([phi_now], [percussion.d_omega_d_phi(c_now, math.radians(phi_now))], "k*", ms=12,
                 label=f"this impact (C_ID {c_now:.3f})")
        ax2.plot([c_now], [percussion.d_omega_d_cid(c_now, math.radians(phi_now))], "k*", ms=12,
                 label=f"this impact (phi {phi_now:.1f} deg)")
    ax1.set(xlabel="impact angle phi (deg)", ylabel="dOmega~/dphi (1/rad)",
            title="(a) sensitivity to the impact angle, eq. (7)")
    ax2.set(xlabel="C_ID (-)", ylabel="dOmega~/dC_ID (-)", title="(b) sensitivity to the impact point, eq. (7)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Fig. 4 sensitivities, link {result.input.link} of {result.robot.name}")
    return save_plot(fig, path)


def feasible_region(result: AnalysisResult, path: Path) -> Path:
    """Figs. 5/6 for the bound W = result.input.omega_bound."""
    W = result.input.omega_bound
    phi_min = math.degrees(percussion.phi_min(W))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    # Fig. 5: C_ID interval of the corrected eq. (39) at every admissible angle.
    phis = np.linspace(phi_min, 180.0 - phi_min, 241)
    lo, hi = [], []
    for p in phis:
        a, b = percussion.c_id_range(math.radians(p), W)
        lo.append(a)
        hi.append(b)
    ax1.fill_betweenx(phis, lo, hi, color="tab:green", alpha=0.3, label=f"Omega~ <= {W:g}")
    ax1.plot(lo, phis, "g-", hi, phis, "g-")
    for p in (phi_min, 180.0 - phi_min):
        ax1.axhline(p, color="grey", ls=":", lw=0.8)
    ax1.text(1.0, phi_min, f" phi_min = {phi_min:.2f} deg (eq. 37)", fontsize=7, va="bottom", ha="center")
    # Fig. 6: Omega~ against C_ID on lines of constant phi.
    c = np.linspace(0.0, 2.0, 401)
    for p in (30.0, 45.0, 60.0, 70.0, 80.0, 90.0):
        ax2.plot(c, percussion.omega_tilde(c, np.full_like(c, math.radians(p))), lw=1, label=f"phi = {p:g} deg")
    floor = np.abs(1.0 - c)
    ax2.fill_between(c, floor, W, where=floor <= W, color="tab:green", alpha=0.3, label=f"feasible, Omega~ <= {W:g}")
    ax2.axhline(W, color="tab:green", ls="--", lw=1)
    c_now, phi_now = result.c_id, _folded_phi_deg(result.phi)
    if phi_min <= phi_now <= 180.0 - phi_min:
        b, cc = percussion.c_id_range(math.radians(phi_now), W)
        ax2.plot([b, cc], [W, W], "ko", ms=5)
        ax2.annotate(f"C_ID {b:.3f} / {cc:.3f} at phi {phi_now:.1f} deg", (b, W), xytext=(5, 8),
                     textcoords="offset points", fontsize=7)
    if math.isfinite(c_now):
        k = result.input.link - 1
        ax1.plot([c_now], [phi_now], "k*", ms=12, label="this impact")
        ax2.plot([c_now], [result.omega_single], "k*", ms=12, label="this impact, eq. (7), free joint")
        ax2.plot([c_now], [result.omega[k]], "rD", ms=7, label=f"this impact, exact at joint {k + 1}")
    ax1.set(xlabel="C_ID (-)", ylabel="impact angle phi (deg)", xlim=(-0.1, 2.1), ylim=(0, 180),
            title=f"(Fig. 5) feasible impacts for Omega~ <= {W:g}")
    ax2.set(xlabel="C_ID (-)", ylabel="Omega~ (-)", xlim=(0, 2), ylim=(0, 1.05),
            title="(Fig. 6) Omega~ on lines of constant phi, eq. (7)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    return save_plot(fig, path)


#: Heat-map cost, measured on the Table 1 robot (2 links, 2 loaded cores): 24 s and 460 MB more
#: for 1001 x 1001 impacts than for 81 x 73, i.e. about 25 us and 0.5 kB per impact. The grid's
#: bound (1001 x 1001, analysis.grid) keeps it under a minute and 1 GB; above a few seconds a
#: progress line goes to stderr.
GRID_SECONDS_PER_POINT = 25e-6
PROGRESS_AFTER = 5.0


def omega_grid(result: AnalysisResult):
    """Exact and eq. (7) Omega~ over impact location x angle on the last link.

    Returns
    -------
    s : (n_s,) distances along the last link's joint-to-CM line, m
    phi : (n_phi,) impact angles from that line, rad
    exact : (n, n_phi, n_s) exact Omega~ at each joint
    eq7 : (n_phi, n_s) eq. (7) for the last link alone
    """
    robot = result.robot
    n = robot.n
    link = robot.links[-1]
    n_s, n_phi = result.input.grid
    s = np.linspace(0.02 * link.length, link.length, n_s)
    phi = np.radians(np.linspace(2.0, 178.0, n_phi))
    S, PHI = np.meshgrid(s, phi)
    joints = result.input.joints
    seconds = S.size * GRID_SECONDS_PER_POINT * max(1.0, n / 2)
    if seconds > PROGRESS_AFTER:
        print(f"preimpact analyze: heat map of {n_s} x {n_phi} impacts, estimated {seconds:.0f} s",
              file=sys.stderr, flush=True)
    # the parametric Functions of the robot's structure (dynamics.store.STORE): built once per structure
    scan = parametric(robot).impact_scan(n, joints).map(S.size)
    out = scan(q=result.input.q, v=result.input.v, s=S.ravel()[None, :], phi=PHI.ravel()[None, :],
               impulse=result.impulse_norm, dtau=result.input.dtau if joints != "ic2" else np.zeros(len(robot.actuated)),
               theta=robot.parameter_values())
    exact = np.array(out["omega"]).reshape(n, n_phi, n_s)
    eq7 = np.array(out["omega_single"]).reshape(n_phi, n_s)
    return s, phi, exact, eq7


def heat_map(result: AnalysisResult, path: Path) -> Path:
    """Exact multibody Omega~ at each joint over impact location x angle, CoP marked."""
    robot = result.robot
    n = robot.n
    s, phi, exact, eq7 = omega_grid(result)
    W = result.input.omega_bound
    link = robot.links[-1]
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n + 0.8, 4.2), squeeze=False)
    vmax = max(1.0, float(np.nanmax(exact)))
    for i, ax in enumerate(axes[0]):
        mesh = ax.pcolormesh(s, np.degrees(phi), exact[i], shading="auto", cmap="viridis", vmin=0.0, vmax=vmax)
        ax.contour(s, np.degrees(phi), exact[i], levels=[W], colors="w", linestyles="--", linewidths=1)
        if i == n - 1:
            ax.contour(s, np.degrees(phi), eq7, levels=[W], colors="r", linestyles=":", linewidths=1)
        ax.plot([link.l_cop], [90.0], "r*", ms=14, mec="k", label=f"CoP ({link.l_cop:.4f} m, 90 deg)")
        if result.input.link == n:
            e = np.array([link.cm, link.cm_offset]) / link.rho
            ax.plot([float(np.dot(result.input.point, e))], [_folded_phi_deg(result.phi)], "wo", ms=6, mec="k",
                    label="this impact")
        ax.set(xlabel=f"impact point along link {n}'s joint-CM line (m)", ylabel="impact angle phi (deg)",
               title=f"exact Omega~ at joint {i + 1}")
        ax.legend(fontsize=7, loc="lower right")
        fig.colorbar(mesh, ax=ax, label="Omega~ (-)")
    mode = "IC2" if result.input.joints == "ic2" else "/".join(result.modes)
    fig.suptitle(f"{robot.name}: joints {mode}, q = [{', '.join(f'{math.degrees(a):g}' for a in result.input.q[3:])}]"
                 f" deg; dashed: exact Omega~ = {W:g}, dotted (last joint): eq. (7) = {W:g}")
    return save_plot(fig, path)


def write_plots(result: AnalysisResult, outdir: Path) -> list[Path]:
    """Write the three plots into ``outdir`` (created if missing); returns the paths."""
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PreimpactError(f"--plot: cannot create the directory {str(outdir)!r} ({exc.strerror})") from None
    return [sensitivity(result, outdir / "sensitivity.png"), feasible_region(result, outdir / "feasible_region.png"),
            heat_map(result, outdir / "omega_heatmap.png")]


def save_plot(fig, path: Path) -> Path:
    """Lay out, write (atomically, 110 dpi) and close ``fig``; a failed write is a one-line PreimpactError."""
    fig.tight_layout()
    try:
        save_figure(fig, path, dpi=110)
    except OSError as exc:
        raise PreimpactError(f"--plot: cannot write {str(path)!r} ({exc.strerror})") from None
    finally:
        plt.close(fig)
    return path
