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
    w = res.impact_window_s
    if w:
        ax.axvspan(w[0], w[1], color="0.9", zorder=0)


def _unit(token: str) -> str:
    """A unit token of the key style as printed on an axis (``m_s`` -> m/s, ``Nm`` -> N m)."""
    return {"m_s": "m/s", "rad_s": "rad/s", "Nm": "N m"}.get(token, token)


def plot_runs(robot, runs: dict, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write reactions.png (local x/y reaction at every joint, as Fig. 11a), torques.png (actuator
    efforts, as Fig. 11b) and base.png (base velocity) for the runs {name: SimulationResult} of
    ``robot``; every label is the robot's (joint, actuator and coordinate names)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    first = next(iter(runs.values()))
    n = robot.n
    paths = []
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.8 * n), sharex=True, squeeze=False)
    for i in range(n):
        for c, (ax, lab) in enumerate(zip(axes[i], ("x (along link)", "y (normal)"))):
            for name, res in runs.items():
                ax.plot(res.t, res.N_local[c, i], label=name)
            _shade(ax, first)
            ax.set_ylabel(f"{robot.joint_names[i]} local {lab} (N)")
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"Joint reaction forces in the child link's frame {title}")
    fig.tight_layout()
    paths.append(out / "reactions.png")
    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)

    n_act = len(robot.actuators)
    fig, axes = plt.subplots(n_act, 1, figsize=(9, 2.4 * n_act), sharex=True, squeeze=False)
    for j in range(n_act):
        ax = axes[j, 0]
        for name, res in runs.items():
            ax.plot(res.t, res.tau[j], label=name)
        _shade(ax, first)
        act = robot.actuators[j]
        ax.set_ylabel(f"{act.name} ({_unit(act.unit)})")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"Actuator efforts {title}")
    fig.tight_layout()
    paths.append(out / "torques.png")
    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)

    base = [(name, _unit(unit)) for name, unit in zip(robot.v_names, robot.v_units)][:robot.nv - robot.n]
    fig, axes = plt.subplots(len(base), 1, figsize=(9, 2.2 * len(base)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for j, (coord, unit) in enumerate(base):
        for name, res in runs.items():
            axes[j].plot(res.t, res.v[j], label=name)
        _shade(axes[j], first)
        axes[j].set_ylabel(f"{coord} ({unit})")
        axes[j].grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Base velocity {title}")
    fig.tight_layout()
    paths.append(out / "base.png")
    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)
    return paths
