"""Shared setup for the agents tests: one intra-op thread (small nets contend with two)."""

from __future__ import annotations

import torch

torch.set_num_threads(1)
