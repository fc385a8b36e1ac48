"""The MLPs and their optimizer, tuned for small-batch updates on one CPU thread.

Two precisions (`Config.precision`):
- fp32: every layer in float32. `Dense` and `FusedAdam` give bit-identical numbers to
  `nn.Linear` and `torch.optim.Adam(fused=True)` (tests/test_nets.py checks it).
- bf16: the hidden layers multiply in bfloat16, which CPUs with AMX run several times faster
  (CPUs without native bf16 get the same arithmetic, emulated in fp32).
  The fp32 weights stay the master copy: Adam and Polyak averaging act on them, and the bf16
  copies are refreshed once per optimizer step (`MLP.sync`), not cast at every call. The
  output layer stays fp32, so Q values, actions and predicted deltas (what losses, targets
  and their clamp are computed from) keep fp32 resolution: in bf16 a Q of -20 would be
  rounded to a multiple of 0.125.
"""

from __future__ import annotations

import torch
from torch import nn

from mrher.config import DOMAINS

PRECISIONS = DOMAINS["precision"]
LOW = torch.bfloat16
# oneDNN builds a kernel for every new matrix shape (then caches it). Rows of inference calls
# whose count varies (FR's rollouts, the relabeled share of a batch) are padded to a
# multiple of this, so a run meets a few shapes, not hundreds. The fp32 emulation builds no
# kernels, so there the padded rows would be work for nothing (and MKL's products of the real
# rows are the same with or without them: docs/fast-path.md).
ROW_BUCKET = 32


class Dense(nn.Linear):
    """`nn.Linear` as mm + in-place bias add.

    `addmm` first copies the broadcast bias into the output, then accumulates the product on
    top (an extra strided pass per layer); adding the bias after the product is the same sum
    in the same order, and the same parameters and state_dict keys."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.mm(x, self.weight.t()).add_(self.bias)


# Whether this CPU multiplies bf16 in hardware (AVX-512 with avx512_bf16, or AMX). Elsewhere
# the bf16 path emulates: on AVX2 only, torch's bf16 matmul falls back to a kernel many times
# slower than fp32 and the fused kernel below does not exist; on AVX-512 without avx512_bf16,
# oneDNN runs bf16 but converts in software, several times slower than the emulation below
# (docs/fast-path.md, benchmarks/bf16_path.py). The emulation holds its bf16 values in
# fp32 tensors (`HELD`), multiplied in fp32 and each product rounded once to bf16. That is
# oneDNN's arithmetic (a product of two bf16 numbers is exact in fp32, sums accumulate in
# fp32, the output is rounded once), so a run keeps its numerics on either kind of CPU and
# only the summation order differs, as it does between any two GEMM kernels. Holding them in
# fp32 rather than widening bf16 operands at every multiply saves a pass over each operand.
BF16_FLAGS = ("avx512_bf16", "amx_bf16")  # /proc/cpuinfo's names of a bf16 multiply


def cpu_multiplies_bf16(cpuinfo: str | None) -> bool | None:
    """Whether the CPU described by the text of /proc/cpuinfo has a bf16 multiply; None when
    that text is missing (not Linux) and says nothing."""
    if cpuinfo is None:
        return None
    flags = next((line.split(":", 1)[1].split() for line in cpuinfo.splitlines()
                  if line.startswith("flags")), [])
    return any(flag in flags for flag in BF16_FLAGS)


def read_cpuinfo() -> str | None:
    """The text of /proc/cpuinfo, None where there is none (not Linux)."""
    try:
        with open("/proc/cpuinfo") as f:
            return f.read()
    except OSError:
        return None


# whether oneDNN runs bf16 here at all (in hardware or converting in software)
ONEDNN_BF16 = bool(torch.backends.mkldnn.is_available()
                   and hasattr(torch.ops.mkldnn, "_linear_pointwise")
                   and torch.ops.mkldnn._is_mkldnn_bf16_supported())
NATIVE_BF16 = ONEDNN_BF16 and cpu_multiplies_bf16(read_cpuinfo()) is not False


def _round_native(t: torch.Tensor) -> torch.Tensor:
    return t.to(LOW)


def _round_emulated(t: torch.Tensor) -> torch.Tensor:
    return t.to(LOW).to(torch.float32)


def _mm_native(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.mm(a, b)


def _mm_emulated(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return _round_emulated(torch.mm(a, b))


def _sum_emulated(g: torch.Tensor) -> torch.Tensor:
    return _round_emulated(g.sum(0))


def _linear_relu_fused(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    # oneDNN's linear with the bias add and ReLU fused into the multiply: one pass over the
    # output instead of three (bf16 elementwise passes cost a third of a multiply each)
    return torch.ops.mkldnn._linear_pointwise(x, w, b, "relu", [], "")


def _linear_relu_emulated(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    # as the fused kernel: bias and ReLU on the fp32 accumulator, one rounding to bf16
    return _round_emulated(torch.mm(x, w.t()).add_(b).relu_())


def use_native_bf16(native: bool) -> None:
    """Choose the bf16 path's operations on held values (round to bf16, multiply, bias
    gradient, layer): oneDNN's bf16 kernels or the fp32 emulation. Chosen at import from the
    CPU; benchmarks/bf16_path.py times both. Networks made or synced after the call use it."""
    global NATIVE_BF16, HELD, _round, _mm_low, _sum_low, _linear_relu
    NATIVE_BF16, HELD = native, (LOW if native else torch.float32)
    if native:
        _round, _mm_low, _sum_low, _linear_relu = (_round_native, _mm_native,
                                                   lambda g: g.sum(0), _linear_relu_fused)
    else:
        _round, _mm_low, _sum_low, _linear_relu = (_round_emulated, _mm_emulated,
                                                   _sum_emulated, _linear_relu_emulated)


use_native_bf16(NATIVE_BF16)


class _LowPrecisionMLP(torch.autograd.Function):
    """Forward and backward of a bf16 MLP, written out: the hidden layers multiply by the bf16
    copies, and the gradients land as fp32 on the fp32 masters (the Function's inputs).

    Written by hand rather than left to autograd because each bf16 layer would otherwise be
    four graph nodes (mm, bias add, ReLU, cast) with their own elementwise passes; here a layer
    is one fused forward kernel and, backward, a mask, two multiplies and a bias sum."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, net: MLP, *masters: torch.Tensor) -> torch.Tensor:
        low, (out_w, out_b) = net.low, masters[-2:]
        hs = [_round(x)]
        for i in range(0, len(low), 2):
            hs.append(_linear_relu(hs[-1], low[i], low[i + 1]))
        h = hs[-1].float()
        ctx.hs, ctx.h, ctx.low = hs, h, low
        ctx.save_for_backward(out_w)
        return torch.mm(h, out_w.t()).add_(out_b)

    @staticmethod
    def backward(ctx, gy: torch.Tensor):
        (out_w,) = ctx.saved_tensors
        hs, low = ctx.hs, ctx.low
        # the actor's step backpropagates through the critic for its input only
        weights = ctx.needs_input_grad[2]
        grads: list[torch.Tensor | None] = [None] * len(low)
        out_grads = [gy.t().mm(ctx.h), gy.sum(0)] if weights else [None, None]
        g = _round(gy.mm(out_w))
        for layer in range(len(low) // 2 - 1, -1, -1):
            g = torch.ops.aten.threshold_backward(g, hs[layer + 1], 0)
            if weights:
                grads[2 * layer] = _mm_low(g.t(), hs[layer]).float()
                grads[2 * layer + 1] = _sum_low(g).float()
            if layer > 0 or ctx.needs_input_grad[0]:
                g = _mm_low(g, low[2 * layer])
        dx = g.float() if ctx.needs_input_grad[0] else None
        return (dx, None, *grads, *out_grads)


class MLP(nn.Sequential):
    """`layers` hidden ReLU layers of `hidden` units, then a linear output, in `precision`.

    The modules (and so the state_dict keys) are the same in both precisions: a bf16 net
    loads an fp32 net's weights and the other way round. Gradients always land on the fp32
    parameters."""

    def __init__(self, inp: int, out: int, hidden: int, layers: int,
                 precision: str = "fp32") -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"unknown precision {precision!r}; valid: {', '.join(PRECISIONS)}")
        mods: list[nn.Module] = []
        for i in range(layers):
            # in place: one memory pass less per layer; autograd keeps the output it needs
            mods += [Dense(inp if i == 0 else hidden, hidden), nn.ReLU(inplace=True)]
        mods.append(Dense(hidden, out))
        super().__init__(*mods)
        self.precision = precision
        self.param_grads = True  # False: backward computes the input's gradient only
        # the parameter lists, built once rather than by walking the modules at every call
        # (the Parameter objects never change: loads copy into them)
        self._masters = list(self.parameters())
        self._hidden = [p for m in self.dense()[:-1] for p in (m.weight, m.bias)]
        # bf16 copies of the hidden layers' (weight, bias), flat, refreshed by `sync` (held in
        # `HELD`: bf16, or fp32 where bf16 is emulated)
        self.low: list[torch.Tensor] = []
        if precision == "bf16":
            self.low = [_round(p.detach()) for p in self._hidden]
            self.register_load_state_dict_post_hook(lambda module, _keys: module.sync())

    def dense(self) -> list[Dense]:
        return [m for m in self if isinstance(m, Dense)]

    def hidden_params(self) -> list[nn.Parameter]:
        """The fp32 master weights of the hidden layers, in the order of `low`."""
        return list(self._hidden)

    def compute_weights(self) -> list[torch.Tensor]:
        """(weight, bias) of every layer, flat, as the forward pass multiplies by them."""
        if not self.low:
            return [t.detach() for t in self.parameters()]
        return [*self.low, *(t.detach() for t in self[-1].parameters())]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.low:
            return super().forward(x)
        if torch.is_grad_enabled():
            params = self._masters if self.param_grads else [p.detach() for p in self._masters]
            return _LowPrecisionMLP.apply(x, self, *params)
        n = x.shape[0]
        rows = n if n <= ROW_BUCKET or not NATIVE_BF16 else -(-n // ROW_BUCKET) * ROW_BUCKET
        h, low = _round(x), self.low
        if rows != n:
            h = torch.nn.functional.pad(h, (0, 0, 0, rows - n))
        for i in range(0, len(low), 2):
            h = _linear_relu(h, low[i], low[i + 1])
        return self[-1](h[:n].float())

    @torch.no_grad()
    def sync(self) -> None:
        """Refresh the bf16 copies from the fp32 masters."""
        if self.low and self.low[0].dtype == LOW:
            torch._foreach_copy_(self.low, self._hidden)  # the copy rounds
        elif self.low:
            torch._foreach_copy_(self.low, [p.to(LOW) for p in self._hidden])


def mlp(inp: int, out: int, hidden: int, layers: int, precision: str = "fp32") -> MLP:
    """`layers` hidden ReLU layers of `hidden` units, then a linear output."""
    return MLP(inp, out, hidden, layers, precision)


class FusedAdam(torch.optim.Adam):
    """Adam whose step calls the fused CPU kernel directly, on the fp32 masters of `nets`.

    `torch.optim.Adam(fused=True).step` spends more time grouping tensors and checking
    arguments than in the kernel itself for nets this small (docs/fast-path.md). Here the
    tensor lists are built once; the state lives in the usual Adam state, so state_dict and
    checkpoints are unchanged. One parameter group, no weight decay, no amsgrad.

    For bf16 nets the step is followed by one refresh of their bf16 copies. The private
    `_fused_adam_` op is used when this torch has it (checked once), else the public fused
    step."""

    def __init__(self, params, lr: float) -> None:
        """`params`: a module (its parameters, and the bf16 copies of its MLPs), or plain
        parameters."""
        nets = [params] if isinstance(params, nn.Module) else []
        if nets:
            params = list(params.parameters())
        super().__init__(params, lr=lr, fused=True)
        if len(self.param_groups) != 1:
            raise ValueError("FusedAdam takes one parameter group")
        self._mlps = [m for n in nets for m in n.modules() if isinstance(m, MLP) and m.low]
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
        if _HAS_FUSED_OP:
            params, exp_avgs, exp_avg_sqs, steps = self._tensor_lists()
            group = self.param_groups[0]
            beta1, beta2 = group["betas"]
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(params, [p.grad for p in params], exp_avgs, exp_avg_sqs, [],
                               steps, amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
                               weight_decay=0.0, eps=group["eps"], maximize=False,
                               grad_scale=None, found_inf=None)
        else:
            torch.optim.Adam.step(self)
        for m in self._mlps:
            m.sync()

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


_HAS_FUSED_OP = hasattr(torch, "_fused_adam_") and hasattr(torch, "_foreach_add_")
