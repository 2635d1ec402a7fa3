"""pal-zoo environments: the shared pendulum and its dynamics, rewards and rendering."""

from pal_zoo import shared_pendulum_v0
from pal_zoo.dynamics import PendulumDynamics, wrap_angle
from pal_zoo.rewards import REWARDS, make_reward

__all__ = ["shared_pendulum_v0", "PendulumDynamics", "wrap_angle", "REWARDS", "make_reward"]
