"""Drawing the shared pendulum without a window, and writing rollouts as GIFs."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

AGENT_COLOURS = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189)]


def draw_frame(
    phi: float, controls: Sequence[float], limits: Sequence[float], size: int = 256
) -> np.ndarray:
    """An RGB frame (``size x size x 3`` uint8): the rod, and one arc per agent for its control.

    Each agent's arc spans an angle proportional to its control over its limit,
    clockwise for negative controls, drawn at its own radius and colour.
    """
    img = Image.new("RGB", (size, size), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    c = size / 2
    rod = 0.38 * size
    # phi = 0 is upright; positive phi turns the rod counter-clockwise on screen.
    tip = (c - rod * math.sin(phi), c - rod * math.cos(phi))
    draw.line([(c, c), tip], fill=(60, 60, 60), width=max(2, size // 24))
    r_tip = size // 28
    draw.ellipse(
        [tip[0] - r_tip, tip[1] - r_tip, tip[0] + r_tip, tip[1] + r_tip], fill=(40, 40, 40)
    )
    draw.ellipse([c - 4, c - 4, c + 4, c + 4], fill=(0, 0, 0))
    for i, (u, lim) in enumerate(zip(controls, limits)):
        share = max(-1.0, min(1.0, float(u) / float(lim))) if lim else 0.0
        if abs(share) < 1e-3:
            continue
        radius = size * (0.1 + 0.05 * i)
        span = 180.0 * share
        start, end = (-90.0 - span, -90.0) if span > 0 else (-90.0, -90.0 - span)
        box = [c - radius, c - radius, c + radius, c + radius]
        draw.arc(box, start, end, fill=AGENT_COLOURS[i % len(AGENT_COLOURS)], width=3)
    return np.asarray(img)


def write_gif(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write RGB frames as an animated GIF and return its path."""
    if not frames:
        raise ValueError("write_gif needs at least one frame")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path


def record_rollout(
    env,
    policy: Callable[[str, np.ndarray], np.ndarray] | None = None,
    n_steps: int = 200,
    path: str | Path = "rollout.gif",
    seed: int | None = 0,
    fps: int | None = None,
) -> Path:
    """Roll a parallel env (``render_mode="rgb_array"``) for ``n_steps`` and write a GIF.

    ``policy(agent, observation) -> action``; without one, agents sample their spaces.
    """
    if env.render_mode != "rgb_array":
        raise ValueError("record_rollout needs an env made with render_mode='rgb_array'")
    obs, _ = env.reset(seed=seed)
    for agent in env.agents:
        env.action_space(agent).seed(seed)
    frames = [env.render()]
    for _ in range(n_steps):
        if not env.agents:
            break
        actions = {
            a: (policy(a, obs[a]) if policy else env.action_space(a).sample()) for a in env.agents
        }
        obs, *_ = env.step(actions)
        frames.append(env.render())
    return write_gif(frames, path, fps=fps or env.metadata["render_fps"])
