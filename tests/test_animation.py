"""Animations (planner/animation.py): the GIF is written headless, has the frames asked for, and
the robot moves between them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageChops

from dynamics.errors import ConfigError
from planner.animation import MAX_FRAMES, animate_plan, animate_series
from planner.config import load_problem
from planner.series import TimeSeries

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def gif_frames(path):
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(im.convert("RGB"))
        return frames


def moving_series(robot, n=30):
    t = np.linspace(0, 1, n)
    q = np.zeros((n, robot.nq))
    v = np.zeros((n, robot.nv))
    if robot.kind == "spatial":
        q[:, 6] = 1.0
        q[:, 7:] = np.radians([20, 40, -30, -70, 25, 50, 0])
        q[:, 8] += np.linspace(0, 1.2, n)          # joint 2 swings
    else:
        q[:, 3] = np.linspace(-1.5, 0.5, n)
        q[:, 4] = 1.0
    react = np.zeros((n, robot.n, 3 if robot.kind == "spatial" else 2))
    react[:, :, 0] = np.linspace(0, 5, n)[:, None]
    phase = ["approach"] * (n // 2) + ["impact"] * 3 + ["post_impact"] * (n - n // 2 - 3)
    return TimeSeries.of(robot, t, q, v, reactions=react, phase=phase)


@pytest.mark.slow
@pytest.mark.parametrize("problem", ["spatial_iiwa_satellite.yaml", "table1_planar.yaml"])
def test_gif_written_with_the_frames_and_motion(tmp_path, problem):
    robot = load_problem(PROBLEMS / problem).robot
    s = moving_series(robot)
    dim = 3 if robot.kind == "spatial" else 2
    impact = {"point": np.ones((len(s.t), dim)), "force": np.tile(np.r_[0.0, 0.0, -10.0][:dim] if dim == 3
                                                                  else np.r_[0.0, -10.0], (len(s.t), 1))}
    paths = animate_series(robot, s, tmp_path / "run.gif", impact=impact, max_frames=12)
    assert paths[0].suffix == ".gif" and paths[0].stat().st_size > 0
    frames = gif_frames(paths[0])
    assert len(frames) == 12
    assert ImageChops.difference(frames[0], frames[-1]).getbbox() is not None


def test_plan_hook_and_frame_bound(tmp_path):
    robot = load_problem(PROBLEMS / "table1_planar.yaml").robot
    s = moving_series(robot, n=8)
    paths = animate_plan(robot, s, tmp_path, impact={"point": [1.0, 1.0], "impulse": [0.0, -5.0]})
    assert len(gif_frames(paths[0])) == 8
    with pytest.raises(ConfigError, match="max_frames"):
        animate_series(robot, s, tmp_path / "x.gif", max_frames=MAX_FRAMES + 1)
