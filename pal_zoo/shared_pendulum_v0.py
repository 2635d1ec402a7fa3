"""Shared pendulum (v0): N agents swing up and hold one pendulum together.

This environment is the example system of the PAL paper (Köpf, Nitsch, Flad,
Hohmann): a pendulum that two agents control at once, each with its own reward,
each seeing the others' controls only after they were applied.

| Import               | ``from pal_zoo import shared_pendulum_v0``           |
|----------------------|------------------------------------------------------|
| Actions              | Continuous                                           |
| Parallel API         | Yes (native); AEC via ``env()``                      |
| Agents               | ``agents = ["agent_0", ..., "agent_{N-1}"]``         |
| Action shape         | ``(1,)``                                             |
| Action values        | ``[-control_limit_i, control_limit_i]``              |
| Observation shape    | ``(2,)``, or ``(1 + N,)`` with ``observe_partner_action`` |
| Observation values   | ``phi`` in (-pi, pi], ``omega`` (unbounded for ``paper``, [-8, 8] for ``gym``) |

Agents
    ``agent_0`` .. ``agent_{N-1}``; ``n_agents=1`` gives the single-agent pendulum.

Observations
    ``[phi, omega]`` as float32, ``phi`` wrapped to (-pi, pi] with 0 upright,
    followed by the partners' previous applied controls (in agent order, own
    control left out; zeros before the first step) when ``observe_partner_action``
    is set.

Actions
    A control (angular acceleration, rad/s^2) of shape ``(1,)`` (a scalar is also
    accepted). Out-of-range actions are **clipped** to the agent's limit; the
    applied (clipped) controls of all agents are reported in ``infos``. NaN or
    infinite actions, wrong shapes, unknown or missing agents raise ``ValueError``
    naming the agent and the problem.

Dynamics (``pal_zoo.dynamics``)
    ``dynamics="paper"`` (default): explicit Euler, unit control gain, no speed
    clip; it adds energy every step, so a free pendulum ends up spinning.
    ``dynamics="gym"``: Gym's ``Pendulum`` (semi-implicit Euler, gain 3/(m l^2),
    speed clipped to ``max_speed``, summed control clipped to
    ``total_control_limit``); with the others at zero it equals ``Pendulum-v1``.

Rewards (``pal_zoo.rewards``)
    Per agent, from the registry: ``cooperative`` ``-phi^2 - 0.1 omega^2 - 0.01 u_i^2``,
    ``diff_goal_symmetric`` ``-(|phi| - pi/4)^2 - 0.1 omega^2 - 0.1 u_i^2``,
    ``diff_goal_positive`` ``-(phi - pi/4)^2 - 0.1 omega^2 - 0.1 u_i^2``. Rewards
    are computed on the state before the step and the agent's applied control,
    as in Gym's Pendulum.

Starting state
    ``phi ~ U(-pi, pi)``, ``omega ~ U(-8, 8)`` (ranges are arguments), or
    ``reset(options={"state": (phi, omega)})``. ``reset(seed=...)`` makes the
    whole trajectory reproducible.

Episode end
    None by default: a continuing run (``max_cycles=None``); with ``max_cycles``
    every agent is truncated after that many steps. There are no terminations.

Infos
    ``infos[agent]["applied_controls"]``: all agents' applied controls (np.ndarray
    of shape (N,)), and the agent's own reward terms ``reward_angle``,
    ``reward_speed`` and ``reward_control`` (floats that sum to its reward; zero
    at reset). The keys are the same at reset and step.

Arguments
    ``parallel_env(n_agents=2, dynamics="paper", control_limit=5.0,
    total_control_limit=10.0, rewards=None, dt=0.05, max_cycles=None,
    observe_partner_action=False, render_mode=None, g=10.0, m=1.0, l=1.0,
    max_speed=8.0, reset_phi_range=(-pi, pi), reset_omega_range=(-8, 8))``.
    ``control_limit`` is one number or one per agent; ``rewards`` is one reward
    name (or ``{"name": ..., **weights}``) for all or one per agent.

Rendering
    ``render_mode="rgb_array"`` draws the rod and one arc per agent's control,
    with no window; ``pal_zoo.rendering.record_rollout`` writes a GIF.

Version history
    v0: initial release.
"""

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from pal_zoo.envs.shared_pendulum import SharedPendulumEnv

__all__ = ["env", "parallel_env", "raw_env", "SharedPendulumEnv"]


def parallel_env(**kwargs) -> SharedPendulumEnv:
    """The native parallel form."""
    return SharedPendulumEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC form without wrappers."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs):
    """The AEC form with PettingZoo's usual clip and order-enforcing wrappers."""
    aec = raw_env(**kwargs)
    aec = wrappers.ClipOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)
