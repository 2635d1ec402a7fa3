"""Learning parts on TorchRL + tensordict: DDPG, partner identification, imagination, controllers.

Imports go one way: ``agents`` uses ``pal_zoo`` (dynamics and rewards) and never ``experiments``.
"""
