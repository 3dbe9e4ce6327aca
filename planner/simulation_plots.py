"""Time plots of simulation runs (``preimpact simulate --plot DIR``), headless (Agg)."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .outputs import save_figure  # noqa: E402


def _shade(ax, res):
    w = res.get("impact_window")
    if w:
        ax.axvspan(w[0], w[1], color="0.9", zorder=0)


def plot_runs(runs: dict, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write reactions.png (local x/y reaction at every joint, as Fig. 11a), torques.png (motor and
    wheel torques, as Fig. 11b) and base.png (base velocity) for the runs {name: SimulationResult}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    first = next(iter(runs.values()))
    n = first.N_local.shape[1]
    paths = []
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), sharex=True, squeeze=False)
    for i in range(n):
        for c, (ax, lab) in enumerate(zip(axes[i], ("x (along link)", "y (normal)"))):
            for name, res in runs.items():
                ax.plot(res.t, res.N_local[c, i], label=name)
            _shade(ax, first)
            ax.set_ylabel(f"joint {i + 1} local {lab} (N)")
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"Joint reaction forces in the child link's frame {title}")
    fig.tight_layout()
    paths.append(out / "reactions.png")
    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)

    n_act = first.tau.shape[0]
    fig, axes = plt.subplots(n_act, 1, figsize=(9, 2.4 * n_act), sharex=True, squeeze=False)
    for j in range(n_act):
        ax = axes[j, 0]
        for name, res in runs.items():
            ax.plot(res.t, res.tau[j], label=name)
        _shade(ax, first)
        ax.set_ylabel(f"{first.tau_names[j]} (N m)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"Motor and wheel torques {title}")
    fig.tight_layout()
    paths.append(out / "torques.png")
    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for j, lab in enumerate(("base v_x (m/s)", "base v_y (m/s)", "base rate (rad/s)")):
        for name, res in runs.items():
            axes[j].plot(res.t, res.v[j], label=name)
        _shade(axes[j], first)
        axes[j].set_ylabel(lab)
        axes[j].grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Base velocity {title}")
    fig.tight_layout()
    paths.append(out / "base.png")
    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)
    return paths
