"""DDPG on TorchRL: actor, critic, ``DDPGLoss``, exploration and the update step."""

from agents.ddpg.learner import DDPGLearner, DDPGParams

__all__ = ["DDPGLearner", "DDPGParams"]
