"""The MLPs and their optimizer, tuned for small-batch updates on one CPU thread.

A 3x256 update at batch 256 is ~5 ms of matrix multiplies; everything around them (bias
copies, optimizer bookkeeping) is overhead we keep small. Both changes here give bit-identical
numbers to `nn.Linear` and `torch.optim.Adam(fused=True)` (tests/test_nets.py checks it).
"""

from __future__ import annotations

import torch
from torch import nn


class Dense(nn.Linear):
    """`nn.Linear` as mm + in-place bias add.

    `addmm` first copies the broadcast bias into the output, then accumulates the product on
    top (an extra strided pass per layer); adding the bias after the product is the same sum
    in the same order, and the same parameters and state_dict keys."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.mm(x, self.weight.t()).add_(self.bias)


def mlp(inp: int, out: int, hidden: int, layers: int) -> nn.Sequential:
    """`layers` hidden ReLU layers of `hidden` units, then a linear output."""
    mods: list[nn.Module] = []
    for i in range(layers):
        # in place: one memory pass less per layer; autograd keeps the output it needs
        mods += [Dense(inp if i == 0 else hidden, hidden), nn.ReLU(inplace=True)]
    mods.append(Dense(hidden, out))
    return nn.Sequential(*mods)


class FusedAdam(torch.optim.Adam):
    """Adam whose step calls the fused CPU kernel directly.

    `torch.optim.Adam(fused=True).step` spends more time grouping tensors and checking
    arguments (~0.35 ms) than in the kernel itself (~0.15 ms for a 3x256 net). Here the tensor
    lists are built once; the state lives in the usual Adam state, so state_dict and
    checkpoints are unchanged. One parameter group, no weight decay, no amsgrad."""

    def __init__(self, params, lr: float) -> None:
        super().__init__(params, lr=lr, fused=True)
        if len(self.param_groups) != 1:
            raise ValueError("FusedAdam takes one parameter group")
        self._lists: tuple | None = None

    def _tensor_lists(self) -> tuple:
        if self._lists is None:
            params = self.param_groups[0]["params"]
            for p in params:
                state = self.state[p]
                if not state:  # what Adam._init_group creates for fused=True
                    state["step"] = torch.zeros((), dtype=torch.float32)
                    state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    state["exp_avg_sq"] = torch.zeros_like(p,
                                                           memory_format=torch.preserve_format)
            self._lists = (params, *([self.state[p][k] for p in params]
                                     for k in ("exp_avg", "exp_avg_sq", "step")))
        return self._lists

    @torch.no_grad()
    def step(self, closure=None) -> None:  # noqa: ARG002 - the Optimizer signature
        params, exp_avgs, exp_avg_sqs, steps = self._tensor_lists()
        group = self.param_groups[0]
        beta1, beta2 = group["betas"]
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(params, [p.grad for p in params], exp_avgs, exp_avg_sqs, [], steps,
                           amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
                           weight_decay=0.0, eps=group["eps"], maximize=False,
                           grad_scale=None, found_inf=None)

    # Optimizer.__init__ wraps an unmarked `step` in its hook and profiler wrapper (~50 us a
    # call); marking it skips that: step hooks are not supported here
    step.hooked = True

    def zero_grad(self, set_to_none: bool = True) -> None:  # noqa: ARG002 - always to None
        for p in self.param_groups[0]["params"]:
            p.grad = None

    def __setstate__(self, state: dict) -> None:  # copy/pickle keep only Adam's own fields
        super().__setstate__(state)
        self._lists = None

    def load_state_dict(self, state_dict: dict) -> None:
        super().load_state_dict(state_dict)
        self._lists = None  # the loaded state tensors replace the cached ones
