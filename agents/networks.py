"""MLP builders with the paper's initialisation, shared by actor, critic and partner model."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torchrl.modules import MLP

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "sigmoid": nn.Sigmoid,
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
}
INITS = ("paper_uniform", "default")


class ScaledTanh(nn.Module):
    """``limit * tanh(x)``: keeps a deterministic actor inside its control range.

    With a linear output the actor's raw output soon leaves the range and the
    clipped control no longer responds to exploration noise (STACK-NOTES).
    """

    def __init__(self, limit: float):
        super().__init__()
        self.limit = float(limit)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.limit * torch.tanh(x)


def make_mlp(
    in_features: int,
    out_features: int,
    cells: Sequence[int],
    activation: str = "sigmoid",
    init: str = "paper_uniform",
    hidden_init_bound: float = 1.0,
    output_init_bound: float = 1.0,
) -> MLP:
    """A TorchRL ``MLP``; ``paper_uniform`` draws weights from U[-b, b] and zeroes biases."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
    if init not in INITS:
        raise ValueError(f"init must be one of {INITS}, got {init!r}")
    if not cells or any(int(c) < 1 for c in cells):
        raise ValueError(f"hidden layer sizes must be positive integers, got {list(cells)}")
    mlp = MLP(
        in_features=in_features,
        out_features=out_features,
        num_cells=[int(c) for c in cells],
        activation_class=ACTIVATIONS[activation],
    )
    if init == "paper_uniform":
        linears = [m for m in mlp.modules() if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for k, layer in enumerate(linears):
                bound = output_init_bound if k == len(linears) - 1 else hidden_init_bound
                layer.weight.uniform_(-bound, bound)
                layer.bias.zero_()
    return mlp
