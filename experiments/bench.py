"""``make bench``: real-time factors per setup and preset, and the cost of one DDPG update.

Everything is measured in this one run, on this machine, so the ratios compare
like with like (the machines are shared and noisy: read ratios, not absolutes).

1. One DDPG update through our modules (``DDPGLearner.update`` with the stock
   ``DDPGLoss`` and with the fused loss) against the same networks updated in
   plain PyTorch (hand-written losses, Adam, clipping, soft update).
2. Per-real-step cost of each part of a PAL agent (identification, imagined
   steps, DDPG updates) under each preset: what bounds the real-time factor.
3. The real-time factor of each setup under each preset: ``reality.duration_s``
   of the real loop, learning included.
"""

from __future__ import annotations

import argparse
import copy
import logging
import statistics
import time

import torch
from tensordict import TensorDict

from agents.ddpg import DDPGLearner, DDPGParams
from experiments.config import Config, compose_config, validate
from experiments.factory import build_controllers, build_env
from experiments.reality import RealityLoop

SETUPS = ("baseline", "oblivious", "pal", "pal_diff_reward")
PRESETS = ("fast", "paper")


def load_config(overrides: list[str]) -> Config:
    return validate(compose_config(overrides))


def _median_ms(fn, n: int, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - start) / n * 1e3)
    return statistics.median(times)


def _batch(n: int, obs_dim: int = 2) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.randn(n, obs_dim),
            "action": torch.rand(n, 1) * 10 - 5,
            "next": {
                "observation": torch.randn(n, obs_dim),
                "reward": -torch.rand(n, 1) * 10,
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )


class PlainDDPG:
    """The same networks and maths in plain PyTorch: the reference for our modules' overhead."""

    def __init__(self, learner: DDPGLearner):
        p = learner.params
        self.actor = copy.deepcopy(learner.actor.module)
        self.critic = copy.deepcopy(learner.critic.module)
        self.actor_t = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_t = copy.deepcopy(self.critic).requires_grad_(False)
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=p.actor_lr, fused=p.fused_adam)
        self.c_opt = torch.optim.Adam(self.critic.parameters(), lr=p.critic_lr, fused=p.fused_adam)
        self.gamma, self.tau, self.clip = p.gamma, p.tau, p.grad_clip
        self.src = list(self.actor.parameters()) + list(self.critic.parameters())
        self.tgt = list(self.actor_t.parameters()) + list(self.critic_t.parameters())

    def update(self, s, a, r, s2, term) -> None:
        with torch.no_grad():
            y = r + self.gamma * (~term) * self.critic_t(torch.cat((s2, self.actor_t(s2)), -1))
        loss_c = (self.critic(torch.cat((s, a), -1)) - y).pow(2).mean()
        self.c_opt.zero_grad()
        loss_c.backward()
        torch.nn.utils.clip_grad_norm_(self.critic.parameters(), self.clip)
        self.c_opt.step()
        self.critic.requires_grad_(False)
        loss_a = -self.critic(torch.cat((s, self.actor(s)), -1)).mean()
        self.a_opt.zero_grad()
        loss_a.backward()
        self.critic.requires_grad_(True)
        torch.nn.utils.clip_grad_norm_(self.actor.parameters(), self.clip)
        self.a_opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.tgt, self.src, self.tau)


def bench_update(preset: str, n: int) -> dict[str, float]:
    c = load_config([f"preset={preset}"])
    params = {}
    for backend in ("torchrl", "fused"):
        params[backend] = DDPGParams(**{**vars(c.ddpg), "update_backend": backend})
    batch = _batch(c.ddpg.batch_size)
    out = {}
    for backend, p in params.items():
        learner = DDPGLearner(2, c.env.control_limit, p)
        out[backend] = _median_ms(lambda lr=learner: lr.update(batch), n)
    plain = PlainDDPG(DDPGLearner(2, c.env.control_limit, params["fused"]))
    s, a = batch["observation"], batch["action"]
    r, s2, term = batch["next", "reward"], batch["next", "observation"], batch["next", "terminated"]
    out["plain"] = _median_ms(lambda: plain.update(s, a, r, s2, term), n)
    return out


def bench_pal_parts(preset: str, n: int) -> dict[str, float]:
    """Milliseconds per real step per agent spent in each part of a PAL."""
    c = load_config([f"preset={preset}", "+setup=pal"])
    env = build_env(c)
    pal = build_controllers(c, env)["agent_0"]
    im = c.imagination
    rounds_per_step = c.env.dt / im.round_interval_s
    for _ in range(pal.identifier.capacity):
        pal.identifier.buffer.add(
            TensorDict({"observation": torch.randn(2), "partner_action": torch.randn(1)}, [])
        )
    ident = _median_ms(pal.identifier.train, max(5, n // 10))
    pal.learner.store(_batch(max(c.ddpg.warmup, c.ddpg.batch_size) * 2))
    step = _median_ms(pal.imagine_step, max(5, n // 10))
    update = _median_ms(lambda: pal.learner.train(1), max(5, n // 10))
    return {
        "identification": ident / c.partner.interval_steps,
        "imagined steps": step * im.steps_per_round * rounds_per_step,
        "DDPG updates": update * im.updates_per_round * rounds_per_step,
    }


def bench_rtf(setup: str, preset: str, duration_s: float) -> float:
    c = load_config([f"preset={preset}", f"+setup={setup}", f"reality.duration_s={duration_s}"])
    torch.manual_seed(c.seed)
    env = build_env(c)
    loop = RealityLoop(env, build_controllers(c, env), round(duration_s / c.env.dt))
    wall = loop.run(c.seed)
    return duration_s / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--fast-duration",
        type=float,
        default=20.0,
        help="real seconds per setup under the fast preset",
    )
    parser.add_argument(
        "--paper-duration",
        type=float,
        default=2.0,
        help="real seconds per setup under the paper preset",
    )
    parser.add_argument("--updates", type=int, default=200, help="timed updates per repeat")
    args = parser.parse_args()
    torch.set_num_threads(1)
    logging.getLogger("torchrl").setLevel(logging.WARNING)

    print("== One DDPG update (median ms; plain = same networks in plain PyTorch) ==")
    print(
        f"{'preset':8s} {'batch':>5s} {'DDPGLoss':>9s} {'fused':>7s} {'plain':>7s} "
        f"{'DDPGLoss/plain':>14s} {'fused/plain':>11s}"
    )
    for preset in PRESETS:
        r = bench_update(preset, args.updates)
        batch = load_config([f"preset={preset}"]).ddpg.batch_size
        print(
            f"{preset:8s} {batch:5d} {r['torchrl']:9.3f} {r['fused']:7.3f} {r['plain']:7.3f} "
            f"{r['torchrl'] / r['plain']:14.2f} {r['fused'] / r['plain']:11.2f}"
        )

    print("\n== Where a PAL agent's time goes (ms per real step per agent) ==")
    for preset in PRESETS:
        parts = bench_pal_parts(preset, args.updates)
        total = sum(parts.values())
        detail = ", ".join(f"{k} {v:.1f} ({v / total:.0%})" for k, v in parts.items())
        print(
            f"{preset:8s} total {total:7.1f} ms: {detail}; two agents bound the "
            f"real-time factor at about {50.0 / (2 * total):.2f}"
        )

    print("\n== Real-time factor (simulated s / wall s, learning included; >= 1 keeps up) ==")
    print(f"{'setup':16s} " + " ".join(f"{p:>8s}" for p in PRESETS))
    for setup in SETUPS:
        cells = []
        for preset in PRESETS:
            duration = args.fast_duration if preset == "fast" else args.paper_duration
            cells.append(f"{bench_rtf(setup, preset, duration):8.2f}")
        print(f"{setup:16s} " + " ".join(cells))
    print(
        f"(fast preset over {args.fast_duration:g} s of real time, paper preset over "
        f"{args.paper_duration:g} s; both from the start of a run)"
    )


if __name__ == "__main__":
    main()
