"""The fast path: bf16 layers over fp32 masters, the batched ensemble, lockstep evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mrher import explore, nets
from mrher.cli import main
from mrher.config import resolve
from mrher.episode import run_episode
from mrher.nets import FusedAdam, mlp
from mrher.train import Run


def test_bf16_mlp_trains_fp32_masters_and_refreshes_its_copies_once_per_step():
    torch.manual_seed(0)
    net = mlp(13, 4, 64, 3, "bf16")
    ref = mlp(13, 4, 64, 3, "fp32")
    ref.load_state_dict(net.state_dict())
    assert all(p.dtype == torch.float32 for p in net.parameters())
    # bf16 values, held as bf16 or (where bf16 is emulated) as fp32
    assert all(w.dtype == nets.HELD for w in net.low) and len(net.low) == 6
    x = torch.randn(32, 13)
    out, out32 = net(x), ref(x)
    assert out.dtype == torch.float32  # the output layer is fp32
    assert (out - out32).abs().max() < 0.05 * out32.abs().max()
    opt = FusedAdam(net, 1e-2)
    before = [p.detach().clone() for p in net.hidden_params()]
    opt.zero_grad()
    net(x).pow(2).mean().backward()
    opt.step()
    # the masters moved, and the copies are the new masters rounded to bf16
    assert all(not torch.equal(a, b) for a, b in zip(before, net.hidden_params(), strict=True))
    for w, m in zip(net.low, net.hidden_params(), strict=True):
        assert torch.equal(w, m.detach().to(torch.bfloat16).to(nets.HELD))
    # loading fp32 weights refreshes the copies too
    net.load_state_dict(ref.state_dict())
    assert torch.equal(net.low[0], ref[0].weight.detach().to(torch.bfloat16).to(nets.HELD))


def _grads(net, x):
    xi = x.clone().requires_grad_()
    (net(xi) * torch.linspace(-1, 1, 3)).sum().backward()
    return [xi.grad, *(p.grad for p in net.parameters())]


def test_hand_written_backward_is_autograds_when_the_low_precision_is_fp32(monkeypatch):
    """The bf16 path's forward and backward, run with fp32 as its 'low' precision, give
    exactly autograd's gradients: the formulas are right, what remains in bf16 is rounding."""
    monkeypatch.setattr(nets, "LOW", torch.float32)
    monkeypatch.setattr(nets, "_linear_relu", nets._linear_relu_emulated)
    torch.manual_seed(1)
    net, ref = mlp(10, 3, 64, 3, "bf16"), mlp(10, 3, 64, 3, "fp32")
    ref.load_state_dict(net.state_dict())
    x = torch.randn(128, 10)
    for g, r in zip(_grads(net, x), _grads(ref, x), strict=True):
        assert torch.equal(g, r)


def _within_a_bf16_ulp(a: torch.Tensor, b: torch.Tensor) -> bool:
    # a bf16 ulp is 2^-8 to 2^-7 of the value (8 significant bits), so 2^-7 admits the one-ulp
    # flips that a different summation order causes at rounding midpoints; the absolute term
    # covers sums that cancel to near zero, where fp32's accumulated error is larger than the
    # result's own ulp
    return torch.allclose(a.float(), b.float(), rtol=2.0**-7, atol=1e-5)


def test_emulated_bf16_is_onednns_arithmetic_with_one_rounding():
    """On CPUs without native bf16 the bf16 values are held in fp32, multiplied in fp32 and
    rounded once. The products of bf16 numbers are exact in fp32, so the result is the
    exactly rounded one up to the summation order: within one bf16 ulp of a float64
    reference (and of oneDNN's own kernels where this CPU has them)."""
    torch.manual_seed(3)
    x, w = torch.randn(64, 96).bfloat16(), torch.randn(128, 96).bfloat16()
    b = torch.randn(128).bfloat16()
    exact = (x.double() @ w.double().t() + b.double()).relu().to(torch.bfloat16)
    ours = nets._linear_relu_emulated(x.float(), w.float(), b.float())
    # fp32 holding bf16 values: rounding it again changes nothing
    assert ours.dtype == torch.float32 and torch.equal(ours, nets._round_emulated(ours))
    assert _within_a_bf16_ulp(ours, exact)
    product = nets._mm_emulated(x.float(), w.float().t())
    assert _within_a_bf16_ulp(product, (x.double() @ w.double().t()).to(torch.bfloat16))
    if nets.ONEDNN_BF16:  # oneDNN's bf16, native or not
        assert _within_a_bf16_ulp(nets._linear_relu_fused(x, w, b), ours)
        assert _within_a_bf16_ulp(nets._mm_native(x, w.t()), product)


@pytest.mark.skipif(not nets.ONEDNN_BF16, reason="no oneDNN bf16")
def test_both_bf16_paths_compute_the_same_network_up_to_summation_order():
    chosen = nets.NATIVE_BF16
    torch.manual_seed(2)
    x = torch.randn(64, 10)
    try:
        nets.use_native_bf16(True)
        onednn = mlp(10, 3, 64, 3, "bf16")
        assert onednn.low[0].dtype == torch.bfloat16
        out, grads = onednn(x), _grads(onednn, x)
        nets.use_native_bf16(False)
        emulated = mlp(10, 3, 64, 3, "bf16")
        emulated.load_state_dict(onednn.state_dict())
        emulated.sync()
        assert emulated.low[0].dtype == torch.float32
        assert torch.allclose(emulated(x), out, rtol=2.0**-6, atol=1e-4)
        for g, r in zip(_grads(emulated, x), grads, strict=True):
            assert (g - r).norm() <= 0.02 * r.norm()
    finally:
        nets.use_native_bf16(chosen)


def test_emulated_inference_rows_do_not_depend_on_row_padding(monkeypatch):
    # the emulation multiplies the rows it is given (no padding to ROW_BUCKET); its results
    # must be those the padded calls gave, or runs resumed across the change would move
    chosen = nets.NATIVE_BF16
    torch.manual_seed(3)
    try:
        nets.use_native_bf16(False)
        net = mlp(31, 4, 256, 3, "bf16")
        shapes = []
        # undone before the finally restores the CPU's path, not after it
        with monkeypatch.context() as m, torch.no_grad():
            m.setattr(nets, "_linear_relu", lambda x, w, b: shapes.append(x.shape[0]) or
                      nets._linear_relu_emulated(x, w, b))
            for n in (1, 33, 50, 205, 256):
                x = torch.randn(n, 31)
                h = nets._round(torch.cat([x, torch.zeros(-n % nets.ROW_BUCKET, 31)]))
                for i in range(0, len(net.low), 2):  # the hidden layers on padded rows
                    h = nets._linear_relu_emulated(h, net.low[i], net.low[i + 1])
                assert torch.equal(net(x), net[-1](h[:n]))
        assert 33 in shapes and 205 in shapes
    finally:
        nets.use_native_bf16(chosen)


def test_bf16_gradients_follow_the_fp32_ones():
    torch.manual_seed(1)
    net, ref = mlp(10, 3, 64, 3, "bf16"), mlp(10, 3, 64, 3, "fp32")
    ref.load_state_dict(net.state_dict())
    x = torch.randn(128, 10)
    ours, theirs = _grads(net, x), _grads(ref, x)
    for i, (g, r) in enumerate(zip(ours, theirs, strict=True)):
        assert g.dtype == torch.float32 and g.shape == r.shape
        # bf16 keeps 8 bits of mantissa; rounding compounds towards the input
        assert (g - r).norm() < (0.15 if i == 0 else 0.05) * r.norm()
    # with no input gradient asked for, the parameters still get theirs
    net.zero_grad()
    net(x).sum().backward()
    assert all(p.grad is not None for p in net.parameters())


def test_lockstep_evaluation_equals_episodes_one_after_another(tmp_path):
    cfg = resolve({"algo": "rher", "env": "FetchPush", "precision": "fp32", "hidden": 32,
                   "progress": False, "tensorboard": False})
    run = Run(cfg, tmp_path)
    run.store(run.collect_episode()[0])  # normalizer statistics, as after training
    rng = run.test_env.unwrapped.np_random.bit_generator
    start = rng.state
    success, eps = run.evaluate(6)
    after = rng.state
    rng.state = start
    one_by_one = [run_episode(run.test_env,
                              lambda o, g: explore.test_action(run.agent, run.dec, o, g))
                  for _ in range(6)]
    assert success == sum(e.success for e in one_by_one) / 6
    for e, f in zip(eps, one_by_one, strict=True):
        assert np.array_equal(e.obs, f.obs) and np.array_equal(e.actions, f.actions)
    # the test env's RNG goes on from the same place: the next evaluation matches too
    assert rng.state == after


def test_precision_is_recorded_and_kept_on_resume(tmp_path, capsys):
    from conftest import TINY

    run = tmp_path / "run"
    args = ["--algo", "her", "--env", "FetchReach", *TINY]
    assert main(["train", "--out", str(run), "--epochs", "1", "--precision", "fp32", *args]) == 0
    assert '"precision": "fp32"' in (run / "config.json").read_text()
    assert main(["train", "--resume", str(run), "--precision", "bf16"]) == 2
    assert "cannot change precision" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "bad"), "--precision", "fp16", *args]) == 2
    assert "fp16" in capsys.readouterr().err


@pytest.mark.parametrize("native", [True, False])
def test_bf16_on_a_cpu_without_native_bf16_says_so(tmp_path, capsys, monkeypatch, native):
    from conftest import TINY

    monkeypatch.setattr(nets, "NATIVE_BF16", native)
    args = ["--algo", "her", "--env", "FetchReach", "--epochs", "1", *TINY]
    assert main(["train", "--out", str(tmp_path / "bf16"), "--precision", "bf16", *args]) == 0
    assert ("no bf16 multiply" in capsys.readouterr().out) == (not native)
    assert main(["train", "--out", str(tmp_path / "fp32"), "--precision", "fp32", *args]) == 0
    assert "no bf16 multiply" not in capsys.readouterr().out


@pytest.mark.parametrize(("flags", "native"), [
    ("fpu sse2 avx2 fma", False),                        # AVX2 only (Zen 1-3)
    ("fpu avx2 avx512f avx512bw avx512vl", False),       # AVX-512 without a bf16 multiply
    ("fpu avx2 avx512f avx512_bf16 avx512_vnni", True),  # Zen 5, Cooper Lake
    ("fpu avx512f avx512_bf16 amx_bf16 amx_tile", True),  # Sapphire Rapids
])
def test_bf16_is_native_only_where_the_cpu_multiplies_it(flags, native):
    cpuinfo = f"processor\t: 0\nmodel name\t: Some CPU\nflags\t\t: {flags}\n\n"
    assert nets.cpu_multiplies_bf16(cpuinfo) is native
    assert nets.cpu_multiplies_bf16("processor\t: 0\n") is False  # no flags line: none
    assert nets.cpu_multiplies_bf16(None) is None  # no /proc/cpuinfo: oneDNN decides


@pytest.mark.parametrize("name", ["FetchPush", "Drawer"])
def test_cached_robot_observation_equals_gymnasium_robotics_own(name):
    from mrher.envs import make_env

    fast, stock = make_env(name), make_env(name)
    stock.unwrapped._utils = stock.unwrapped._utils._utils  # the module's own robot_get_obs
    rng = np.random.default_rng(0)
    for od in zip(fast.reset(seed=3)[0].values(), stock.reset(seed=3)[0].values(), strict=True):
        assert np.array_equal(*od)
    for _ in range(30):
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        for x, y in zip(fast.step(a)[0].values(), stock.step(a)[0].values(), strict=True):
            assert np.array_equal(x, y) and x.dtype == y.dtype
