"""Plots of a campaign (``--plot DIR``): Omega~ histograms and CDFs per joint, the tornado chart
of the sensitivities, and the reaction over the perturbed contact points."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.outputs import save_figure
from planner.uncertainty import joint_names


def _plt():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def write_plots(robot, columns: dict, summary: dict, bounds: dict, out: Path, curve=None) -> list[Path]:
    """Write the plots into ``out``; ``curve`` = (s, omega_max): the exact model along the contact
    range with every other input nominal (drawn over the cases)."""
    plt = _plt()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    joints = joint_names(robot)
    omega_b = list(bounds.get("omega_bound", ()))
    if len(omega_b) == 1:
        omega_b = omega_b * len(joints)

    # histogram and CDF per joint
    fig, axes = plt.subplots(2, len(joints), figsize=(3.2 * len(joints), 5.5), squeeze=False)
    for k, j in enumerate(joints):
        x = np.asarray(columns[f"omega_tilde_{j}"], float)
        x = x[np.isfinite(x)]
        ax = axes[0, k]
        ax.hist(x, bins=60, color="tab:blue", alpha=0.8)
        ax.set_title(j)
        ax.set_xlabel("omega_tilde [-]")
        ax.set_ylabel("cases")
        xs = np.sort(x)
        axes[1, k].plot(xs, np.arange(1, xs.size + 1) / max(1, xs.size), color="tab:blue")
        axes[1, k].set_xlabel("omega_tilde [-]")
        axes[1, k].set_ylabel("CDF")
        p99 = summary["statistics"][f"omega_tilde_{j}"]["p99"]
        for a in (ax, axes[1, k]):
            if p99 is not None:
                a.axvline(p99, color="tab:orange", ls="--", label="p99")
            if omega_b:
                a.axvline(omega_b[k], color="tab:red", label="bound")
        if k == 0:
            axes[1, k].legend(fontsize=7)
    fig.tight_layout()
    files.append(save_figure(fig, out / "omega_histograms.png", dpi=110))
    plt.close(fig)

    # tornado chart: the SRC of each input on omega_tilde_max and the exact model's local growth per sd
    sens = summary["sensitivity"]
    src = sens["src"].get("omega_tilde_max", {}).get("coefficients", {})
    co = {k: v for k, v in src.items() if v is not None}
    last = f"omega_tilde_{joints[-1]}"
    growth = {k: r["growth_per_sd"] for k, r in sens.get("local", {}).get(last, {}).items()}
    keys = sorted(set(co) | set(growth), key=lambda k: abs(growth.get(k, 0.0)) + abs(co.get(k, 0.0)) * 1e-12)
    if keys:
        fig, axes = plt.subplots(1, 2, figsize=(11, 0.35 * len(keys) + 1.8), sharey=True)
        y = range(len(keys))
        axes[0].barh(y, [co.get(k, 0.0) for k in keys],
                     color=["tab:red" if co.get(k, 0.0) > 0 else "tab:blue" for k in keys])
        axes[0].axvline(0, color="k", lw=0.8)
        r2 = sens["src"].get("omega_tilde_max", {}).get("r2")
        axes[0].set_xlabel("SRC on omega_tilde_max [-]" + (f" (R^2 = {r2:.2f})" if r2 is not None else ""))
        axes[1].barh(y, [growth.get(k, 0.0) for k in keys], color="tab:green")
        axes[1].set_xlabel(f"|dN_{joints[-1]}/dx| sd / |P| at the nominal case [-]")
        axes[0].set_yticks(list(y))
        axes[0].set_yticklabels(keys, fontsize=8)
        fig.suptitle("sensitivity of the reaction to each uncertain input")
        fig.tight_layout()
        files.append(save_figure(fig, out / "tornado.png", dpi=110))
        plt.close(fig)

    # reaction over the perturbed contact points: Omega~ against the contact coordinate (the nominal
    # model's curve over it), and where across the link the cases struck
    s = np.asarray(columns["contact_s_m"], float)
    om = np.asarray(columns["omega_tilde_max"], float)
    across = "contact_across_m" in columns and np.std(columns["contact_across_m"]) > 0
    fig, axes = plt.subplots(1, 2 if across else 1, figsize=(12 if across else 6.5, 4.5), squeeze=False)
    ax = axes[0, 0]
    ax.scatter(s, om, s=3, alpha=0.35, label="cases")
    if curve is not None:
        ax.plot(curve[0], curve[1], color="k", lw=1.5, label="exact model, other inputs nominal")
    if omega_b:
        ax.axhline(min(omega_b), color="tab:red", label="bound")
    ax.set_xlabel(f"contact along link {robot.n} [m]")
    ax.set_ylabel("omega_tilde_max [-]")
    ax.legend(fontsize=8)
    if across:
        sc = axes[0, 1].scatter(s, np.asarray(columns["contact_across_m"], float), c=om, s=4, cmap="viridis")
        fig.colorbar(sc, ax=axes[0, 1], label="omega_tilde_max [-]")
        axes[0, 1].set_xlabel(f"contact along link {robot.n} [m]")
        axes[0, 1].set_ylabel("contact across the link [m]")
    fig.suptitle("reaction over the perturbed contact points")
    fig.tight_layout()
    files.append(save_figure(fig, out / "contact_points.png", dpi=110))
    plt.close(fig)
    return files
