"""The one place that turns a validated config into objects; objects take plain arguments."""

from __future__ import annotations

import dataclasses
import math

from agents.controllers import BaselineController, Controller, PALController, ScriptedController
from experiments.config import Config
from pal_zoo import shared_pendulum_v0
from pal_zoo.envs.shared_pendulum import SharedPendulumEnv
from pal_zoo.rewards import make_reward


def build_env(c: Config, render_mode: str | None = None) -> SharedPendulumEnv:
    e = c.env
    return shared_pendulum_v0.parallel_env(
        n_agents=e.n_agents,
        dynamics=e.dynamics,
        control_limit=e.control_limit,
        total_control_limit=e.total_control_limit,
        rewards=list(e.rewards),
        dt=e.dt,
        observe_partner_action=e.observe_partner_action,
        render_mode=render_mode,
        g=e.g,
        m=e.m,
        l=e.l,
        max_speed=e.max_speed,
        reset_phi_range=tuple(e.reset_phi_range),
        reset_omega_range=tuple(e.reset_omega_range),
    )


def build_controller(c: Config, env: SharedPendulumEnv, index: int) -> Controller:
    """The controller of agent ``index``, from its kind and the shared sections of the config."""
    kind = c.controllers[index]
    agent = env.possible_agents[index]
    limit = env.control_limits[index]
    if kind == "scripted":
        return ScriptedController(env.dynamics.dt, limit, env.dynamics, c.scripted)
    if kind == "baseline":
        obs_dim = env.observation_space(agent).shape[0]
        return BaselineController(obs_dim, env.dynamics.dt, limit, c.ddpg, c.baseline)
    partner = c.partner if kind == "pal" else dataclasses.replace(c.partner, enabled=False)
    partner_limit = sum(lim for j, lim in enumerate(env.control_limits) if j != index)
    return PALController(
        dt=env.dynamics.dt,
        dynamics=env.dynamics,
        reward=make_reward(c.env.rewards[index]),
        action_limit=limit,
        partner_limit=partner_limit if partner_limit > 0 else math.inf,
        ddpg=c.ddpg,
        partner=partner,
        imagination=c.imagination,
        reset_phi_range=tuple(c.env.reset_phi_range),
        reset_omega_range=tuple(c.env.reset_omega_range),
        seed=c.seed * 1000 + index,
    )


def build_controllers(c: Config, env: SharedPendulumEnv) -> dict[str, Controller]:
    return {a: build_controller(c, env, i) for i, a in enumerate(env.possible_agents)}
