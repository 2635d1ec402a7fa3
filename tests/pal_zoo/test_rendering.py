"""rgb_array rendering and GIF rollouts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from pal_zoo import shared_pendulum_v0
from pal_zoo.rendering import draw_frame, record_rollout, write_gif

ROD_GREY = (60, 60, 60)
WHITE = (255, 255, 255)


def _frame_at(phi: float, **kwargs) -> np.ndarray:
    env = shared_pendulum_v0.parallel_env(n_agents=2, render_mode="rgb_array", **kwargs)
    env.reset(options={"state": (phi, 0.0)})
    return env.render()


def test_render_rgb_array_shape_and_dtype():
    frame = _frame_at(0.3)
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (256, 256, 3)
    assert frame.dtype == np.uint8
    # Mostly white background, with a drawn rod.
    white = np.all(frame == WHITE, axis=-1).mean()
    assert 0.7 < white < 0.999


def test_render_draws_the_rod_where_the_pendulum_is():
    # phi = 0 is upright: the rod runs from the centre up; phi = pi: down; pi/2: left.
    up, down, left = _frame_at(0.0), _frame_at(math.pi), _frame_at(math.pi / 2)
    assert tuple(up[64, 128]) == ROD_GREY and tuple(up[192, 128]) == WHITE
    assert tuple(down[192, 128]) == ROD_GREY and tuple(down[64, 128]) == WHITE
    assert tuple(left[128, 64]) == ROD_GREY and tuple(left[128, 192]) == WHITE
    # Wrapped and unwrapped angles draw the same picture.
    np.testing.assert_array_equal(_frame_at(0.7), _frame_at(0.7 + 2 * math.pi))


def test_render_shows_the_controls():
    env = shared_pendulum_v0.parallel_env(n_agents=2, render_mode="rgb_array")
    env.reset(options={"state": (math.pi, 0.0)})
    before = env.render()
    env.step({"agent_0": 5.0, "agent_1": -5.0})
    after = env.render()
    # The arcs are in the agents' colours (blue and red), absent before any control.
    for colour in [(31, 119, 180), (214, 39, 40)]:
        assert not np.any(np.all(before == colour, axis=-1))
        assert np.any(np.all(after == colour, axis=-1))


def test_render_without_mode_is_none():
    env = shared_pendulum_v0.parallel_env(n_agents=2)
    env.reset(seed=0)
    assert env.render() is None
    env.step({"agent_0": 1.0, "agent_1": 1.0})
    assert env.render() is None


def test_aec_render():
    aec = shared_pendulum_v0.env(n_agents=2, render_mode="rgb_array")
    aec.reset(seed=0)
    frame = aec.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8


def test_draw_frame_size():
    frame = draw_frame(0.5, [1.0], [2.0], size=64)
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8


def test_record_rollout_writes_a_gif(tmp_path):
    env = shared_pendulum_v0.parallel_env(n_agents=2, render_mode="rgb_array")
    path = record_rollout(env, n_steps=12, path=tmp_path / "sub" / "roll.gif", seed=0)
    assert path == tmp_path / "sub" / "roll.gif" and path.stat().st_size > 0
    with Image.open(path) as img:
        assert img.format == "GIF"
        assert img.size == (256, 256)
        assert img.n_frames == 13  # the reset frame and one per step
        assert img.info["duration"] == 1000 // env.metadata["render_fps"]
        img.seek(5)
        assert np.asarray(img.convert("RGB")).shape == (256, 256, 3)


def test_record_rollout_with_policy_and_truncation(tmp_path):
    env = shared_pendulum_v0.parallel_env(n_agents=1, render_mode="rgb_array", max_cycles=4)
    calls = []

    def policy(agent, obs):
        calls.append((agent, obs.shape))
        return np.array([2.0], np.float32)

    path = record_rollout(env, policy=policy, n_steps=50, path=tmp_path / "p.gif", fps=10)
    assert calls == [("agent_0", (2,))] * 4
    with Image.open(path) as img:
        assert img.n_frames == 5  # stopped at truncation
        assert img.info["duration"] == 100


def test_record_rollout_needs_rgb_array(tmp_path):
    env = shared_pendulum_v0.parallel_env(n_agents=1)
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_rollout(env, n_steps=2, path=tmp_path / "x.gif")
    assert not (tmp_path / "x.gif").exists()


def test_write_gif_needs_frames(tmp_path):
    with pytest.raises(ValueError, match="at least one frame"):
        write_gif([], tmp_path / "empty.gif")
