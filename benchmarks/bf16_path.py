"""Which bf16 path is faster on this CPU: oneDNN's bf16 kernels or the fp32 emulation
(mrher/nets.py). One process, one torch thread.

`nets.NATIVE_BF16` picks the path at import from the CPU's flags: oneDNN where the CPU has a
bf16 multiply (avx512_bf16 or AMX), the emulation elsewhere. On AVX-512 without avx512_bf16
oneDNN still runs bf16, converting in software; this script measures what that costs against
the emulation, both with the same numerics (docs/fast-path.md):
(a) one hidden layer, batch 256, 256 -> 256 with bias and ReLU: fp32, oneDNN bf16, emulated;
(b) one DDPG update at batch 256 (FetchPush shapes) on each path, and in fp32;
(c) one update iteration (sample + relabel + update) of HER and of MRHER (+ 2 model updates
    + Foresight Relabeling) on each path, and in fp32.

    python benchmarks/bf16_path.py --out results/benchmarks/<cpu kind>   # [--quick]

Writes bf16_path.json and bf16_path.md there. On a CPU where oneDNN has no bf16 at all
(AVX2 only) the oneDNN column is absent.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch
from throughput import B, H, bench_iteration, best_ms, fill, her_batch, save, tiny_run

from mrher import nets, provenance

PATHS = ("fp32", "onednn", "emulated")


def bench_layer(reps: int, inner: int) -> dict:
    """(a) one hidden layer's forward on each path."""
    torch.manual_seed(0)
    x, w, b = torch.randn(B, H), torch.randn(H, H), torch.randn(H)
    xl, wl, bl = (t.to(nets.LOW) for t in (x, w, b))
    xe, we, be = (t.float() for t in (xl, wl, bl))  # bf16 values held in fp32
    out = {"fp32": best_ms(lambda: torch.mm(x, w.t()).add_(b).relu_(), reps, inner),
           "emulated": best_ms(lambda: nets._linear_relu_emulated(xe, we, be), reps, inner)}
    if nets.ONEDNN_BF16:
        out["onednn"] = best_ms(lambda: nets._linear_relu_fused(xl, wl, bl), reps, inner)
    return out


def bench_update(tmp: Path, name: str, precision: str, reps: int, inner: int) -> float:
    """(b) one DDPG update, a fresh HER minibatch each time, as training has them."""
    run = tiny_run("her", tmp / f"update-{name}", precision)
    fill(run, 20)
    rng = np.random.default_rng(0)
    batches = iter([her_batch(run, rng) for _ in range(max(2, inner // 5) + reps * inner)])
    return best_ms(lambda: run.agent.update(next(batches), 0), reps, inner)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer repeats")
    p.add_argument("--out", default="results/benchmarks")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # training's float mode
    reps, inner = (3, 30) if args.quick else (7, 100)
    chosen = nets.NATIVE_BF16
    res: dict = {"cpu": provenance.cpu(), "torch": torch.__version__, "quick": args.quick,
                 "chosen": "onednn" if chosen else "emulated",
                 "layer_ms": bench_layer(reps, 3 * inner),
                 "update_ms": {}, "her_iteration_ms": {}, "mrher_iteration_ms": {}}
    paths = [q for q in PATHS if q != "onednn" or nets.ONEDNN_BF16]
    with tempfile.TemporaryDirectory() as d:
        for path in paths:
            if path != "fp32":
                nets.use_native_bf16(path == "onednn")
            precision = "fp32" if path == "fp32" else "bf16"
            res["update_ms"][path] = bench_update(Path(d), path, precision, reps, inner)
            it = bench_iteration(Path(d) / path, args.quick, precision)
            res["her_iteration_ms"][path] = it["her_iteration_ms"]
            res["mrher_iteration_ms"][path] = it["mrher_iteration_ms"]
    nets.use_native_bf16(chosen)
    save(Path(args.out), "bf16_path", res, report(res))


def report(res: dict) -> str:
    paths = [q for q in PATHS if q in res["update_ms"]]
    head = {"fp32": "fp32", "onednn": "bf16, oneDNN", "emulated": "bf16, emulated"}

    def row(label: str, values: dict) -> str:
        cells = [f"{values[q]:.3f}" if q in values else "n/a" for q in paths]
        ratio = (f"{values['onednn'] / values['emulated']:.2f}" if "onednn" in values
                 else "n/a")
        return f"| {label} | " + " | ".join(cells) + f" | {ratio} |"

    return "\n".join([
        "# The bf16 path: oneDNN's kernels or the fp32 emulation (one process, one thread)", "",
        f"Made by `python benchmarks/bf16_path.py`; one run on this machine ({res['cpu']}), "
        f"denormals flushed. `nets.NATIVE_BF16` chooses **{res['chosen']}** here.", "",
        "| ms | " + " | ".join(head[q] for q in paths) + " | oneDNN / emulated |",
        "|---|" + "---|" * len(paths) + "---|",
        row(f"one hidden layer, batch {B}, {H} -> {H} with bias and ReLU", res["layer_ms"]),
        row(f"one DDPG update, batch {B}", res["update_ms"]),
        row("HER update iteration (sample + relabel + update)", res["her_iteration_ms"]),
        row("MRHER update iteration (+ 2 model updates + FR)", res["mrher_iteration_ms"]),
    ])


if __name__ == "__main__":
    main()
