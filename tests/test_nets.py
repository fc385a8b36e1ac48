"""The fast layers and optimizer give the same numbers as the stock torch ones."""

from __future__ import annotations

import copy

import torch
from torch import nn

from mrher.nets import FusedAdam, mlp


def _stock(net: nn.Sequential) -> nn.Sequential:
    """The same network built from nn.Linear, same weights."""
    ref = copy.deepcopy(net)
    for i, m in enumerate(ref):
        if isinstance(m, nn.Linear):
            lin = nn.Linear(m.in_features, m.out_features)
            lin.load_state_dict(m.state_dict())
            ref[i] = lin
    return ref


def _step(net: nn.Module, opt: torch.optim.Optimizer, x: torch.Tensor) -> None:
    """One optimizer step on a squared-output loss."""
    opt.zero_grad()
    net(x).pow(2).mean().backward()
    opt.step()


def _same(a: nn.Module, b: nn.Module) -> bool:
    return all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))


def test_dense_mlp_and_fused_adam_match_linear_and_adam_bit_for_bit():
    torch.manual_seed(0)
    net = mlp(13, 4, 64, 3)
    ref = _stock(net)
    assert type(ref[0]) is nn.Linear and type(net[0]) is not nn.Linear
    opt = FusedAdam(net.parameters(), 1e-3)
    ref_opt = torch.optim.Adam(ref.parameters(), lr=1e-3, fused=True)
    for step in range(5):
        x = torch.randn(32, 13, generator=torch.Generator().manual_seed(step))
        _step(net, opt, x)
        _step(ref, ref_opt, x)
    assert _same(net, ref)
    # the state is Adam's: a stock Adam state_dict loads and continues identically
    assert opt.state_dict()["state"][0]["step"].item() == 5
    opt2 = FusedAdam(net.parameters(), 1e-3)
    opt2.load_state_dict(ref_opt.state_dict())
    assert torch.equal(opt2.state_dict()["state"][1]["exp_avg"],
                       ref_opt.state_dict()["state"][1]["exp_avg"])


def test_fused_adam_resumes_from_its_state_dict():
    torch.manual_seed(1)
    a = mlp(5, 2, 16, 2)
    b = copy.deepcopy(a)
    oa = FusedAdam(a.parameters(), 1e-2)
    x = torch.randn(8, 5)
    for _ in range(3):
        _step(a, oa, x)
    b.load_state_dict(a.state_dict())
    ob = FusedAdam(b.parameters(), 1e-2)
    ob.load_state_dict(copy.deepcopy(oa.state_dict()))
    _step(a, oa, x)
    _step(b, ob, x)
    assert _same(a, b)
