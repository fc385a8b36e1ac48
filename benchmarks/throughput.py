"""Throughput benchmark, one process, one torch thread: the fp32 path and the default
(bf16) fast path side by side.

(a) one DDPG update at batch 256 (FetchPush shapes) in each precision, against the matrix
    multiplies that update needs, same shapes, same thread: `update_vs_matmul` (fp32) and
    `update_vs_bf16_matmul` (the fast path against its limit, the same multiplies in bf16).
    Also what the update is beside the multiplies: its fixed cost (the same update with
    8-unit networks: Python, dispatch, autograd), Adam's size-dependent part, and the rest,
    memory-bound elementwise passes (ReLU backward, bias adds, casts).
(b) one update iteration for one subtask, HER (sample + relabel + update) and MRHER (+ 2
    model updates + Foresight Relabeling), in each precision.
(c) one full training epoch (50 trajectories with collection, 40 update iterations after
    each, 50 + 10 test episodes) of RHER and of MRHER on FetchPush, in each precision:
    `rher_epoch_vs_fp32`, `mrher_epoch_vs_fp32`.
(d) our `her` epoch (no evaluation) against Stable-Baselines3 DDPG + HerReplayBuffer at the
    same settings (FetchPush-v4, 3x256 networks, future k=4): `epoch_vs_sb3`.
(e) the fp32 update after a few thousand updates made with IEEE denormals, as runs made
    before `flush_denormals` existed train, timed both ways from that state.

    python benchmarks/throughput.py [--quick]      # needs the bench extra: pip install -e .[bench]

Writes results/benchmarks/throughput.json and throughput.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from mrher import nets, provenance
from mrher.config import resolve
from mrher.nets import PRECISIONS, FusedAdam
from mrher.relabel import sample_batch
from mrher.train import Run

B, H = 256, 256


def best_ms(fn, repeats: int, inner: int) -> float:
    """Best mean over `repeats` timings of `inner` calls (ms): the least disturbed estimate."""
    for _ in range(max(2, inner // 5)):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t) / inner * 1e3)
    return min(times)


def update_matmuls(inp: int, act: int, layers: int = 3) -> list[tuple[int, int, int, str]]:
    """(m, k, n, kind) of every matrix multiply in one DDPG update with 3x256 networks:
    target actor and critic forward; critic forward, weight and input gradients; actor forward,
    critic forward on pi, input gradients back through the critic, actor weight and input
    gradients (the first layer needs no input gradient, except the critic's action input)."""
    a_dims = [inp] + [H] * layers + [act]
    c_dims = [inp + act] + [H] * layers + [1]

    def fwd(d):
        return [(B, i, o, "fwd") for i, o in zip(d[:-1], d[1:], strict=True)]

    def dW(d):
        return [(o, B, i, "dW") for i, o in zip(d[:-1], d[1:], strict=True)]

    def dX(d, first):
        pairs = list(zip(d[:-1], d[1:], strict=True))
        return [(B, o, i, "dX") for n, (i, o) in enumerate(pairs) if n > 0 or first]

    return (fwd(a_dims) + fwd(c_dims)
            + fwd(c_dims) + dW(c_dims) + dX(c_dims, False)
            + fwd(a_dims) + fwd(c_dims) + dX(c_dims, True) + dW(a_dims) + dX(a_dims, False))


def tiny_run(algo: str, out: Path, precision: str = "bf16", **over) -> Run:
    cfg = resolve({"algo": algo, "env": "FetchPush", "seed": 0, "progress": False,
                   "tensorboard": False, "precision": precision, **over})
    out.mkdir(parents=True, exist_ok=True)
    return Run(cfg, out)


def fill(run: Run, episodes: int) -> None:
    for _ in range(episodes):
        ep, _, _ = run.collect_episode()
        run.store(ep)


def her_batch(run: Run, rng: np.random.Generator, n: int = B):
    """A fresh HER minibatch of n transitions, as training samples it."""
    ep, t = run.buffer.sample_index(rng, n)
    return sample_batch(run.buffer, run.dec, 0, run.relabeler, 0.8, rng, ep, t)


def bench_update(tmp: Path, quick: bool, precision: str) -> dict:
    """(a) in one precision: the update, its multiplies, its fixed, Adam and elementwise parts."""
    run = tiny_run("her", tmp / f"her-{precision}", precision)
    fill(run, 20)
    reps, inner = (3, 30) if quick else (7, 100)
    # a fresh minibatch for every timed update, as in training
    rng = np.random.default_rng(0)
    pool = []
    for _ in range(max(2, inner // 5) + reps * inner + inner):
        pool.append(her_batch(run, rng))
    batches = iter(pool)

    def update():
        run.agent.update(next(batches), 0)

    inp = run.agent.actor.net[0].in_features
    shapes = update_matmuls(inp, run.act_dim)
    # the products with the operands laid out as backprop has them: weights are stored
    # (out, in), so the forward multiplies by W^T and the weight gradient is g^T x
    mats = [(torch.randn(m, k), torch.randn(n, k).t()) if kind == "fwd" else
            (torch.randn(k, m).t(), torch.randn(k, n)) if kind == "dW" else
            (torch.randn(m, k), torch.randn(k, n)) for m, k, n, kind in shapes]
    # bf16: the path's own multiply on bf16 values as the path holds them (bf16 on AMX, or
    # fp32 tensors of bf16 values, rounded after the product, where bf16 is emulated)
    mm_fn = torch.mm
    if precision == "bf16":
        mm_fn = nets._mm_low
        mats = [(a.to(torch.bfloat16).to(nets.HELD), b.to(torch.bfloat16).to(nets.HELD))
                for a, b in mats]

    def matmuls():
        for a, b in mats:
            mm_fn(a, b)

    upd = best_ms(update, reps, inner)
    mm = best_ms(matmuls, reps, inner)
    res = {"update_ms": upd, "matmul_ms": mm, "n_matmuls": len(mats),
           "update_vs_matmul": upd / mm, "update_profile_ms": profile_update(update, inner)}
    res.update(bench_floor(tmp, run, reps, inner, precision))
    res["floor_vs_matmul"] = (mm + res["fixed_ms"] + res["adam_size_ms"]) / mm
    # what is left once the multiplies, the fixed cost and Adam are taken out
    res["elementwise_ms"] = upd - mm - res["fixed_ms"] - res["adam_size_ms"]
    return res


def bench_floor(tmp: Path, run: Run, reps: int, inner: int, precision: str) -> dict:
    """The parts of an update that are neither matrix multiplies nor elementwise passes:
    `fixed_ms`, the whole update with 8-unit networks at batch 8 (Python, dispatch, autograd
    bookkeeping, one call of every op); `adam_size_ms`, what the two Adam steps (with, in
    bf16, the refresh of the bf16 copies) add at full size over that."""
    small = tiny_run("her", tmp / f"her-8-{precision}", precision, hidden=8)
    fill(small, 5)
    rng = np.random.default_rng(2)
    batches = iter([her_batch(small, rng, 8) for _ in range(max(2, inner // 5) + reps * inner)])
    fixed = best_ms(lambda: small.agent.update(next(batches), 0), reps, inner)

    def adam_steps(agent):
        # the gradients of the last update, put back before each step
        for opt, net in ((agent.critic_opt, agent.critic.net), (agent.actor_opt,
                                                                agent.actor.net)):
            if not hasattr(net, "_bench_grads"):
                net._bench_grads = [p.grad.clone() for p in net.parameters()]
            for p, g in zip(net.parameters(), net._bench_grads, strict=True):
                p.grad = g
            opt.step()

    adam_full = best_ms(lambda: adam_steps(run.agent), reps, inner)
    adam_small = best_ms(lambda: adam_steps(small.agent), reps, inner)
    # torch's public fused Adam on the same critic and gradients, against ours (which calls
    # the fused kernel directly): does the private call matter?
    import copy

    critic = copy.deepcopy(run.agent.critic)
    for p, q in zip(critic.parameters(), run.agent.critic.parameters(), strict=True):
        p.grad = q.grad.clone() if q.grad is not None else torch.zeros_like(p)
    public = torch.optim.Adam(critic.parameters(), lr=1e-3, fused=True)
    ours = FusedAdam(copy.deepcopy(critic), 1e-3)
    for p, q in zip(ours.param_groups[0]["params"], critic.parameters(), strict=True):
        p.grad = q.grad.clone()

    def public_step():
        public.step()
        critic.net.sync()  # what our step does after the kernel, for a fair comparison

    return {"fixed_ms": fixed, "adam_ms": adam_full, "adam_size_ms": adam_full - adam_small,
            "critic_adam_public_ms": best_ms(public_step, reps, inner),
            "critic_adam_ours_ms": best_ms(ours.step, reps, inner)}


def denormal_fraction(agent) -> float:
    """Share of the Adam moments (both networks) that are float32 denormals."""
    tiny = torch.finfo(torch.float32).tiny
    moments = [v for opt in (agent.actor_opt, agent.critic_opt) for st in opt.state.values()
               for k, v in st.items() if k != "step"]
    n_den = sum(((m != 0) & (m.abs() < tiny)).sum().item() for m in moments)
    return n_den / sum(m.numel() for m in moments)


def bench_midrun(tmp: Path, quick: bool) -> dict:
    """(e): the update after `warmup` IEEE-mode updates, timed without and with flush-to-zero."""
    run = tiny_run("her", tmp / "her-mid", "fp32", flush_denormals=False)
    fill(run, 20)
    rng = np.random.default_rng(1)

    warmup = 500 if quick else 3000
    torch.set_flush_denormal(False)
    for _ in range(warmup):
        run.agent.update(her_batch(run, rng), 0)
    res = {"midrun_warmup_updates": warmup,
           "midrun_denormal_fraction": denormal_fraction(run.agent)}
    reps, inner = (3, 20) if quick else (5, 60)
    for mode, ftz in (("ieee", False), ("ftz", True)):
        torch.set_flush_denormal(ftz)
        batches = iter([her_batch(run, rng) for _ in range(max(2, inner // 5) + reps * inner)])
        res[f"midrun_update_{mode}_ms"] = best_ms(lambda b=batches: run.agent.update(next(b), 0),
                                                  reps, inner)
    return res


def profile_update(update, n: int) -> dict[str, float]:
    """Where one update's time goes: self CPU time per update of its costliest operators
    under torch.profiler (which adds its own overhead: read the shares, not the sum)."""
    from torch.profiler import profile

    with profile() as prof:
        for _ in range(n):
            update()
    ops = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)
    top = {e.key: e.self_cpu_time_total / n / 1e3 for e in ops[:8]}
    top["(all other operators)"] = sum(e.self_cpu_time_total for e in ops[8:]) / n / 1e3
    return top


def bench_iteration(tmp: Path, quick: bool, precision: str) -> dict:
    """(b) one update iteration for one subtask: sample + (models) + relabel + DDPG step."""
    out = {}
    for algo in ("her", "mrher"):
        run = tiny_run(algo, tmp / f"it-{algo}-{precision}", precision)
        fill(run, 20)
        j = run.dec.n_subtasks - 1

        def iteration(run=run, j=j):
            ep, t = run.buffer.sample_index(run.rng, B)
            if run.model is not None:
                run.train_models(ep, t, run.cfg.model_updates_per_batch)
            b = sample_batch(run.buffer, run.dec, j, run.relabeler, 0.8, run.rng, ep, t)
            run.agent.update(b, j)

        out[f"{algo}_iteration_ms"] = best_ms(iteration, 3, 10 if quick else 40)
    out["mrher_vs_her_iteration"] = out["mrher_iteration_ms"] / out["her_iteration_ms"]
    return out


class NoBar:
    def update(self, n):
        pass


def bench_epoch(tmp: Path, algo: str, precision: str, episodes: int) -> float:
    """(c) wall time of one full training epoch: collection, updates and evaluation (50 test
    episodes and the subtask tests), after two epochs have filled the buffer and grown the
    normalizers as a run's first epochs do. One evaluation first builds the copies of the
    test env that lockstep evaluation steps, as a run's first epoch does once for all the
    others (constructions that no later epoch repeats)."""
    run = tiny_run(algo, tmp / f"epoch-{algo}-{precision}", precision,
                   episodes_per_epoch=episodes)
    fill(run, episodes)
    run.evaluate(run.cfg.test_episodes)
    t = time.perf_counter()
    run.train_epoch(NoBar())
    return time.perf_counter() - t


def bench_epoch_ours(tmp: Path, episodes: int) -> float:
    """(d) our `her` epoch at the default precision, no evaluation, as SB3's is timed."""
    run = tiny_run("her", tmp / "epoch-her", test_episodes=0, episodes_per_epoch=episodes)
    fill(run, 2)  # like SB3's learning_starts: the buffer holds data before timing
    t = time.perf_counter()
    run.train_epoch(NoBar())
    return time.perf_counter() - t


def bench_epoch_sb3(episodes: int) -> float:
    import contextlib
    import io

    import gymnasium as gym
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    with contextlib.redirect_stdout(io.StringIO()):
        import gymnasium_robotics
    gym.register_envs(gymnasium_robotics)
    env = gym.make("FetchPush-v4")
    model = DDPG(
        "MultiInputPolicy", env, learning_rate=1e-3, buffer_size=1_000_000, learning_starts=100,
        batch_size=B, tau=0.05, gamma=0.98, train_freq=(1, "episode"), gradient_steps=40,
        action_noise=NormalActionNoise(np.zeros(4), 0.2 * np.ones(4)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        policy_kwargs=dict(net_arch=[H, H, H]), device="cpu", seed=0, verbose=0)
    model.learn(total_timesteps=100)  # fill learning_starts, build everything
    t = time.perf_counter()
    model.learn(total_timesteps=50 * episodes, reset_num_timesteps=False)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer repeats, 10-trajectory epochs")
    p.add_argument("--out", default="results/benchmarks")
    args = p.parse_args()
    torch.set_num_threads(1)
    import tempfile

    episodes = 10 if args.quick else 50
    res: dict = {"torch_threads": torch.get_num_threads(), "cpu": provenance.cpu(),
                 "quick": args.quick, "epoch_trajectories": episodes}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for prec in PRECISIONS:
            torch.set_flush_denormal(True)  # training's float mode, both paths
            res[prec] = bench_update(tmp, args.quick, prec)
            res[prec].update(bench_iteration(tmp, args.quick, prec))
            for algo in ("rher", "mrher"):
                res[prec][f"{algo}_epoch_s"] = bench_epoch(tmp, algo, prec, episodes)
        fp, bf = res["fp32"], res["bf16"]
        res["update_vs_fp32"] = bf["update_ms"] / fp["update_ms"]
        res["update_vs_bf16_matmul"] = bf["update_ms"] / bf["matmul_ms"]
        res["her_iteration_vs_fp32"] = bf["her_iteration_ms"] / fp["her_iteration_ms"]
        res["mrher_iteration_vs_fp32"] = bf["mrher_iteration_ms"] / fp["mrher_iteration_ms"]
        res["rher_epoch_vs_fp32"] = bf["rher_epoch_s"] / fp["rher_epoch_s"]
        res["mrher_epoch_vs_fp32"] = bf["mrher_epoch_s"] / fp["mrher_epoch_s"]
        res["fp32_midrun"] = bench_midrun(tmp, args.quick)
        res["fp32_midrun"]["midrun_update_vs_matmul"] = (
            res["fp32_midrun"]["midrun_update_ftz_ms"] / fp["matmul_ms"])
        res["ours_epoch_s"] = bench_epoch_ours(tmp, episodes)
        # SB3 as its users get it (IEEE denormals), and with our flush-to-zero mode as well
        torch.set_flush_denormal(False)
        res["sb3_epoch_s"] = bench_epoch_sb3(episodes)
        res["epoch_vs_sb3"] = res["ours_epoch_s"] / res["sb3_epoch_s"]
        torch.set_flush_denormal(True)
        res["sb3_ftz_epoch_s"] = bench_epoch_sb3(episodes)
        res["epoch_vs_sb3_ftz"] = res["ours_epoch_s"] / res["sb3_ftz_epoch_s"]
    import stable_baselines3

    res["versions"] = {"torch": torch.__version__,
                       "stable-baselines3": stable_baselines3.__version__,
                       "numpy": np.__version__}
    save(Path(args.out), "throughput", res, report(res))


def save(out: Path, name: str, res: dict, md: str) -> None:
    """A benchmark's record: out/name.json (every number) and out/name.md (printed too)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / f"{name}.md").write_text(md + "\n")
    print(md)


def report(res: dict) -> str:
    fp, bf, mid = res["fp32"], res["bf16"], res["fp32_midrun"]
    n = res["epoch_trajectories"]

    def row(label, key, unit="ms", fmt=".2f"):
        return (f"| {label} | {fp[key]:{fmt}} {unit} | {bf[key]:{fmt}} {unit} | "
                f"{bf[key] / fp[key]:.2f} |")

    md = [
        "# Throughput (one process, one torch thread)", "",
        "Made by `python benchmarks/throughput.py`; numbers from one run on this machine "
        f"({res['cpu']}), both paths with denormals flushed (training's mode).", "",
        "| measure | fp32 | bf16 (default) | bf16 / fp32 |", "|---|---|---|---|",
        row("one DDPG update, batch 256", "update_ms"),
        row(f"its {fp['n_matmuls']} matrix multiplies alone, in the path's precision "
            "(backprop's operand layouts)", "matmul_ms"),
        row("fixed cost: the same update with 8-unit networks at batch 8 (Python, dispatch, "
            "autograd)", "fixed_ms"),
        row("both Adam steps at full size (bf16: with the refresh of the bf16 copies)",
            "adam_ms"),
        row("the rest: elementwise passes (update - multiplies - fixed - Adam's size part)",
            "elementwise_ms"),
        row("the critic's Adam step, torch.optim.Adam(fused=True)", "critic_adam_public_ms"),
        row("the same step, FusedAdam (the fused kernel called directly)",
            "critic_adam_ours_ms"),
        row("HER update iteration (sample + relabel + update)", "her_iteration_ms"),
        row("MRHER update iteration (+ 2 model updates + FR)", "mrher_iteration_ms"),
        row(f"**RHER FetchPush epoch** ({n} trajectories + updates + evaluation)",
            "rher_epoch_s", "s", ".1f"),
        row(f"**MRHER FetchPush epoch** ({n} trajectories + updates + evaluation)",
            "mrher_epoch_s", "s", ".1f"),
        "",
        "| ratio | value |", "|---|---|",
        f"| **rher_epoch_vs_fp32** (target <= 0.6) | **{res['rher_epoch_vs_fp32']:.2f}** |",
        f"| **mrher_epoch_vs_fp32** (target <= 0.5) | **{res['mrher_epoch_vs_fp32']:.2f}** |",
        f"| **update_vs_bf16_matmul**: the bf16 update vs its multiplies in bf16, the limit "
        f"(target <= 2.5) | **{res['update_vs_bf16_matmul']:.2f}** |",
        f"| bf16 floor: multiplies + fixed cost + Adam's size part, vs the multiplies | "
        f"{bf['floor_vs_matmul']:.2f} |",
        f"| fp32 update vs its fp32 multiplies | {fp['update_vs_matmul']:.2f} |",
        f"| fp32 update after {mid['midrun_warmup_updates']} updates in IEEE mode "
        f"({mid['midrun_denormal_fraction']:.0%} of Adam moments denormal) | "
        f"{mid['midrun_update_ieee_ms']:.2f} ms |",
        f"| the same state, denormals flushed | {mid['midrun_update_ftz_ms']:.2f} ms |",
        f"| our `her` epoch ({n} trajectories, no eval, bf16) | {res['ours_epoch_s']:.1f} s |",
        f"| SB3 DDPG + HerReplayBuffer, same settings | {res['sb3_epoch_s']:.1f} s |",
        f"| epoch_vs_sb3 | {res['epoch_vs_sb3']:.2f} |",
        f"| SB3 with denormals flushed too | {res['sb3_ftz_epoch_s']:.1f} s |",
        f"| our epoch vs that | {res['epoch_vs_sb3_ftz']:.2f} |",
    ]
    for prec in PRECISIONS:
        md += ["", f"Where one {prec} update's time goes (torch.profiler, self CPU time per "
               "update; the profiler adds its own overhead: read the shares, not the sum):",
               "", "| operator | ms |", "|---|---|"]
        md += [f"| `{k}` | {v:.3f} |" for k, v in res[prec]["update_profile_ms"].items()]
    return "\n".join(md)


if __name__ == "__main__":
    main()
