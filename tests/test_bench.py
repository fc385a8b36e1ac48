"""Sweeps, Table 1 maths and figures."""

from __future__ import annotations

import fcntl
import json
import shlex
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from mrher import checkpoint
from mrher.bench import specs, sweep
from mrher.bench.table import Curves, bootstrap_steps, cell, per_seed, steps_to, steps_to_holding
from mrher.cli import main


def test_first_crossing_and_the_first_crossing_that_holds():
    steps = np.array([1000.0, 2000, 3000, 4000, 5000, 6000])
    mean = np.array([0.1, 0.95, 0.5, 0.96, 0.97, 0.99])
    assert steps_to(steps, mean, 0.95) == 2000
    assert steps_to(steps, np.array([0.1, 0.2, 0.5, 0.9, 0.9, 0.9]), 0.95) == np.inf
    # a one-epoch spike does not hold; the run from epoch 4 on does
    assert steps_to_holding(steps, mean, 0.95, 3) == 4000
    assert steps_to_holding(steps, np.array([0.1, 0.95, 0.95, 0.5, 0.95, 0.95]), 0.95, 3) == \
        np.inf
    assert steps_to_holding(steps, mean, 0.95, 1) == 2000
    # per seed (rows) at once
    both = steps_to_holding(steps, np.stack([mean, np.ones(6)]), 0.95, 3)
    np.testing.assert_array_equal(both, [4000, 1000])


def test_cells_below_five_seeds_show_the_seeds_range_never_a_ci():
    steps = np.arange(1, 11) * 1000.0
    success = np.array([[float(e >= 3 + s) for e in range(10)] for s in range(5)])
    two = Curves("x", "Env", steps, success[:2], ["seed0", "seed1"])
    assert cell(two, 0.95, 1) == "5K (seeds 4K to 5K)"
    same = Curves("x", "Env", steps, success[[0, 0]], ["seed0", "seed1"])
    assert cell(same, 0.95, 1) == "4K (every seed 4K)"
    five = Curves("x", "Env", steps, success, [f"seed{s}" for s in range(5)])
    assert cell(five, 0.95, 1).startswith("8K [CI ")
    one = Curves("x", "Env", steps, success[:1], ["seed0"])
    assert cell(one, 0.95, 1) == "4K"


def test_a_cell_that_mixes_numerics_says_which_seeds_have_which():
    steps = np.arange(1, 3) * 1000.0
    c = Curves("mrher", "FetchPush", steps, np.zeros((3, 2)), ["seed0", "seed1", "seed3"],
               ["fp32/ieee", "fp32/ieee", "fp32/ftz"])
    assert c.numerics_label() == "MIXED fp32/ftz (3); fp32/ieee (0,1)"
    c.numerics = ["bf16/ftz"] * 3
    assert c.numerics_label() == "bf16/ftz"


def test_bootstrap_ci_brackets_the_seeds():
    steps = np.arange(1, 11) * 1000.0
    # seed s reaches 1.0 at epoch 3 + s and stays
    success = np.array([[float(e >= 3 + s) for e in range(10)] for s in range(5)])
    c = Curves("x", "Env", steps, success, [f"seed{s}" for s in range(5)])
    point, lo, hi = bootstrap_steps(c, 0.95, 1)
    assert point == 8000  # the mean reaches 0.95 only once every seed has
    assert 4000 <= lo <= point <= hi <= 8000
    # a threshold nobody reaches: the upper bound is "not reached"
    c2 = Curves("x", "Env", steps, success * 0.5, c.seeds)
    assert bootstrap_steps(c2, 0.95, 1) == (np.inf, np.inf, np.inf)


def test_bootstraps_are_the_same_every_time_and_leave_numpy_alone():
    from mrher.bench.table import improvement

    steps = np.arange(1, 11) * 1000.0
    rng = np.random.default_rng(3)
    success = np.clip(np.cumsum(rng.uniform(0, 0.25, (5, 10)), axis=1), 0, 1)
    c = Curves("mrher", "FetchPush", steps, success, [f"seed{s}" for s in range(5)])
    r = Curves("rher", "FetchPush", steps, success[::-1] * 0.9, c.seeds)
    np.random.seed(7)
    before = np.random.get_state()[1].copy()
    first = [bootstrap_steps(c, 0.9, 1), improvement([c, r], reps=200)]
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # the caller's state back
    np.random.rand(5)  # whatever the global generator did in between
    assert [bootstrap_steps(c, 0.9, 1), improvement([c, r], reps=200)] == first


def test_per_seed_column_lists_each_seeds_own_crossing():
    steps = np.arange(1, 5) * 2500.0
    success = np.array([[0.1, 0.96, 1.0, 1.0], [0.1, 0.5, 0.9, 0.95], [0.0, 0.2, 0.4, 0.5]])
    c = Curves("rher", "FetchPush", steps, success, ["seed0", "seed3", "seed7"])
    assert per_seed(c, 0.95) == "0: 5K, 3: 10K, 7: > 10K"


def test_specs_name_every_paper_cell():
    t1 = specs.spec("table1")
    assert {(j.algo, j.env) for j in t1} == {(a, e) for a in ("her", "iher", "rher", "mrher")
                                             for e in ("FetchPush", "FetchPickAndPlace")}
    seeds = {}
    for j in t1:
        seeds.setdefault((j.algo, j.env), set()).add(j.seed)
    five = {("rher", e) for e in ("FetchPush", "FetchPickAndPlace")} | {
        ("mrher", e) for e in ("FetchPush", "FetchPickAndPlace")} | {("iher", "FetchPush")}
    assert all(s == ({0, 1, 2, 3, 4} if cell in five else {0, 1}) for cell, s in seeds.items())
    fig4 = {(j.label, j.env, j.seed) for j in specs.spec("fig4")}
    assert {lab for lab, _, _ in fig4} == {"mrher-n1", "mrher", "mrher-n5", "mrher-n7"}
    # 2 seeds per horizon, but n = 3 on PickAndPlace is Table 1's cell: its 5
    assert {s for lab, e, s in fig4 if (lab, e) == ("mrher-n5", "Drawer")} == {0, 1}
    assert {s for lab, e, s in fig4 if (lab, e) == ("mrher", "FetchPickAndPlace")} == set(
        range(5))
    assert len(fig4) == len(specs.spec("fig4")) == 19
    fig5 = specs.spec("fig5")
    assert {j.label for j in fig5} == {"mrher", "rher", "ddpg-fr", "rher-mbr", "rher-eps0.05"}
    assert {j.seed for j in fig5} == {0, 1} and len(fig5) == 10
    control = specs.spec("control")
    assert {(j.label, j.env) for j in control} == {("rher-eps0.05", "FetchPush"),
                                                   ("rher-eps0.05", "FetchPickAndPlace")}
    assert len(control) == 10 and "--random-eps" in control[0].argv(specs.Path("r"))
    fr = specs.spec("fr-reset")
    assert {(j.label, dict(j.overrides)["fr_reset_threshold"]) for j in fr} == {
        ("mrher-noreset", "-1"), ("mrher-reset5mm", "0.005")}
    assert {j.seed for j in fr} == {0, 1} and len(fr) == 4
    assert "--fr-reset-threshold" in fr[0].argv(specs.Path("r"))
    fig3 = {(j.algo, j.env, j.seed) for j in specs.spec("fig3")}
    assert {(a, e) for a, e, _ in fig3} == {(a, e) for a in specs.FIG3_ALGOS for e in (
        "FetchPush", "FetchPickAndPlace", "Drawer", "Insert")}
    assert {(a, e, s) for a, e, s in fig3 if a == "mrher" and e == "FetchPickAndPlace"} == {
        ("mrher", "FetchPickAndPlace", s) for s in range(5)}
    assert {s for a, e, s in fig3 if (a, e) == ("mher", "Drawer")} == {0, 1}
    assert len(fig3) == len(specs.spec("fig3")) == 55
    multi = specs.spec("multi")  # the multi-object issue's runs
    assert sorted((j.label, j.env, j.seed) for j in multi) == sorted(
        [(a, e, s) for a in ("rher", "mrher") for e in ("Push2", "Stack2") for s in (0, 1)]
        + [("her", "Push2", 0), ("her", "Stack2", 0)])
    def flag(job, name):  # the value a job's own argv gives a flag
        argv = job.argv(specs.Path("r"))
        return argv[argv.index(name) + 1]

    # RHER's multi-object settings on TD3, each run to its env-step budget in 60-step episodes
    epochs = {("Push2", "rher"): "167", ("Push2", "mrher"): "167", ("Push2", "her"): "167",
              ("Stack2", "rher"): "334", ("Stack2", "mrher"): "334", ("Stack2", "her"): "84"}
    for job in multi:
        assert flag(job, "--epochs") == epochs[job.env, job.algo]
        assert (flag(job, "--learner"), flag(job, "--episode-steps")) == ("td3", "60")
        assert ("--joint-update" in job.argv(specs.Path("r"))) == (job.algo != "her")
    screen = specs.spec("iher-screen")
    assert {str(j.run_dir(specs.Path("r"))) for j in screen} == {
        f"r/investigations/iher/{lab}/FetchPush/seed{s}"
        for lab in ("heldout", "scale1", "scale1-share0.5") for s in (0, 1)}
    share = next(j for j in screen if j.label.endswith("share0.5")).argv(specs.Path("r"))
    assert share[share.index("--imagine-ratio") + 1] == "0.5"


def test_smoke_sweep_local_then_table_and_plot(tmp_path, capsys):
    root = tmp_path / "results"
    assert main(["sweep", "smoke", "--root", str(root), "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count(": trained") == 6
    # a second sweep skips every complete run
    assert main(["sweep", "smoke", "--root", str(root), "--jobs", "2"]) == 0
    assert capsys.readouterr().out.count("complete, skipped") == 6
    # an interrupted run (fewer epochs done than its config asks) is resumed, not restarted
    run = root / "rher" / "FetchPush" / "seed0"
    cfg = json.loads((run / "config.json").read_text())
    cfg["epochs"] = 3
    (run / "config.json").write_text(json.dumps(cfg))
    assert main(["sweep", "smoke", "--root", str(root), "--jobs", "2"]) == 0
    assert "rher FetchPush seed 0: resumed" in capsys.readouterr().out
    assert sweep.completed_epochs(run) == 3
    # table and figures from the sweep's CSVs
    report = tmp_path / "TABLE1.md"
    assert main(["table", str(root), "--out", str(report)]) == 0
    text = report.read_text()
    for algo in ("her", "rher", "mrher"):
        assert f"| {algo} | FetchPush | 2 |" in text
    assert "Cells of Table 1 still missing" in text and "mrher FetchPickAndPlace seed 4" in text
    assert "| `fig5` | 10 |" in text  # no fig5 run exists yet: all 5 arms x 2 seeds left
    assert main(["plot", str(root), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "FetchPush.png").read_bytes()[:4] == b"\x89PNG"


def test_a_run_never_trains_twice_at_once(tmp_path, capsys):
    from conftest import TINY

    run = tmp_path / "run"
    run.mkdir()
    with open(run / ".lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another process is training it
        assert main(["train", "--out", str(run), *TINY, "--env", "FetchReach",
                     "--algo", "her", "--epochs", "1"]) == 2
    assert "being trained by another process" in capsys.readouterr().err


def test_bad_sweep_input(capsys):
    assert main(["sweep", "table9"]) == 2
    assert "table9" in capsys.readouterr().err
    assert main(["sweep", "smoke", "--seeds", "0,x"]) == 2
    assert "0,x" in capsys.readouterr().err
    assert main(["sweep", "fig3", "--labels", "iher,nosuch", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "'nosuch' not in sweep fig3" in err and "iher" in err.split("its labels:")[1]
    assert main(["sweep", "fig3", "--envs", ",", "--dry-run"]) == 2
    assert "','" in capsys.readouterr().err


def test_a_sweep_runs_only_the_labels_and_envs_asked_for(tmp_path, capsys):
    argv = ["sweep", "fig3", "--root", str(tmp_path), "--seeds", "0,1", "--dry-run"]
    assert main([*argv, "--labels", "iher,mher", "--envs", "Drawer"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == [
        "mher Drawer seed 0", "mher Drawer seed 1", "iher Drawer seed 0", "iher Drawer seed 1"]
    assert main([*argv, "--envs", "Insert"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 10 and all(" Insert seed " in line for line in lines)


def test_smoke_sweep_through_ray(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        jobs = specs.smoke(seeds=(0,))
        results = sweep.run_ray(jobs, tmp_path, "local", 2, lambda j, w: None)
    finally:
        ray.shutdown()
    assert sorted(what for _, what in results) == ["trained"] * 3
    for job in jobs:
        assert sweep.is_complete(job.run_dir(tmp_path))


def test_run_groups_name_the_fields_that_differ(tmp_path):
    from mrher.plot import run_groups

    def run(name, **cfg):
        d = tmp_path / name
        d.mkdir()
        if cfg:
            (d / "config.json").write_text(json.dumps(
                {"env": "FetchPush", "batch_size": 256, "progress": name == "a", **cfg}))
        return d

    dirs = [run("a", algo="rher", seed=0, stage_threshold=0.05, relabel="future"),
            run("b", algo="rher", seed=1, stage_threshold=0.03, relabel="future"),
            run("c")]
    assert run_groups(dirs) == ["rher FetchPush, stage_threshold=0.05",
                                "rher FetchPush, stage_threshold=0.03", str(tmp_path / "c")]
    # what an algorithm sets is not a difference worth naming; seeds share a label
    dirs = [run("d", algo="rher", seed=0, relabel="future", random_eps=0.2),
            run("e", algo="mrher", seed=0, relabel="foresight", random_eps=0.05),
            run("f", algo="mrher", seed=1, relabel="foresight", random_eps=0.05)]
    assert run_groups(dirs) == ["rher FetchPush", "mrher FetchPush", "mrher FetchPush"]
    dirs.append(run("g", algo="mrher", seed=2, relabel="foresight", random_eps=0.3))
    assert run_groups(dirs)[-1] == "mrher FetchPush, random_eps=0.3"


def test_plot_draws_several_columns(tmp_path):
    from mrher.plot import plot_runs

    for seed in (0, 1):
        d = tmp_path / f"s{seed}"
        d.mkdir()
        (d / "config.json").write_text(json.dumps({"algo": "her", "env": "FetchPush",
                                                   "seed": seed}))
        (d / "progress.csv").write_text("epoch,env_steps,test_success,mean_q\n"
                                        "1,2500,0.1,-3\n2,5000,0.2,-2\n")
    out = plot_runs([tmp_path / "s0", tmp_path / "s1"], tmp_path / "p.png",
                    ["test_success", "mean_q"])
    assert out.stat().st_size > 0
    assert main(["plot", str(tmp_path / "s0"), "--column", "test_success,nope",
                 "--out", str(tmp_path / "q.png")]) == 2


def test_probability_of_improvement_of_the_compared_pairs():
    from mrher.bench.table import improvement

    steps = np.arange(1, 11) * 1000.0
    rng = np.random.default_rng(0)
    low = rng.uniform(0.0, 0.3, (5, 10))
    high = rng.uniform(0.7, 1.0, (5, 10))
    seeds = [f"seed{s}" for s in range(5)]
    curves = [Curves("mrher", "FetchPush", steps, high, seeds, ["bf16/ftz"] * 5),
              Curves("rher", "FetchPush", steps, low, seeds, ["bf16/ftz"] * 5),
              Curves("rher-eps0.05", "FetchPush", steps, high[:2], seeds[:2],
                     ["fp32/ftz"] * 2)]
    rows = {tuple(r.split(" | ")[:3]): r for r in improvement(curves, reps=200).splitlines()}
    assert "| 1.00 [1.00, 1.00] |  |" in rows[("| mrher", "rher", "FetchPush")]
    marked = rows[("| mrher", "rher-eps0.05", "FetchPush")]
    assert "preliminary: < 5 seeds" in marked and "numerics differ" in marked
    # below 5 seeds a side: the point estimate, no interval
    assert "| 1.00 (no CI below 5 seeds) |" in rows[("| rher-eps0.05", "rher", "FetchPush")]
    assert "[" not in rows[("| rher-eps0.05", "rher", "FetchPush")].split(" | ")[7]
    # the same curves on both sides: no improvement either way
    same = [Curves("mrher", "FetchPush", steps, low, seeds, ["bf16/ftz"] * 5),
            Curves("rher", "FetchPush", steps, low, seeds, ["bf16/ftz"] * 5)]
    assert "| 0.50 [" in improvement(same, reps=200)


def test_a_sweep_reports_a_diverged_run_and_goes_on(tmp_path, monkeypatch):
    codes = iter([3, 0])  # the first run diverges (exit 3), the second trains
    monkeypatch.setattr(sweep.subprocess, "call", lambda *a, **k: next(codes))
    jobs = specs.smoke((0,))[:2]
    results = sweep.run_local(jobs, tmp_path, 1, lambda job, what: None)
    assert [what.split(" ")[0] for _, what in results] == ["diverged", "trained"]


def test_a_sweep_with_stop_by_passes_it_on_and_starts_nothing_after_a_stop(tmp_path,
                                                                           monkeypatch):
    import time

    calls = []

    def call(argv, **kwargs):
        calls.append(argv)
        return 4  # mrher.cli.STOPPED: the first run stops at the time given

    monkeypatch.setattr(sweep.subprocess, "call", call)
    jobs = specs.smoke((0,))[:3]
    soon = time.time() + 3600
    results = sweep.run_local(jobs, tmp_path, 1, lambda job, what: None, soon)
    whats = [what for _, what in results]
    assert whats[0].startswith("stopped by --stop-by") and len(whats) == 3
    assert whats[1:] == ["not started: an earlier run stopped at --stop-by"] * 2
    assert len(calls) == 1 and calls[0][-2] == "--stop-by"
    assert abs(datetime.fromisoformat(calls[0][-1]).timestamp() - soon) < 1
    _, what = sweep.execute(jobs[1], tmp_path, time.time() - 1)
    assert what == "not started: past --stop-by" and len(calls) == 1


def test_figure_band_is_a_bootstrap_at_5_seeds_and_the_range_below():
    from mrher.bench.figures import band

    rng = np.random.default_rng(0)
    success = np.clip(np.cumsum(rng.uniform(0, 0.1, (5, 30)), 1), 0, 1)
    c = Curves("x", "Env", np.arange(1, 31) * 2500.0, success, [f"seed{i}" for i in range(5)])
    mean, lo, hi = band(c)
    assert (success.min(0) <= lo).all() and (lo <= mean).all() and (mean <= hi).all()
    assert (hi <= success.max(0)).all() and (hi - lo).max() > 0
    assert all(np.array_equal(a, b) for a, b in zip(band(c), (mean, lo, hi), strict=True))
    two = Curves("x", "Env", c.steps, success[:2], c.seeds[:2])
    _, lo2, hi2 = band(two)
    np.testing.assert_array_equal(lo2, success[:2].min(0))
    np.testing.assert_array_equal(hi2, success[:2].max(0))


def test_the_paper_figures_hold_their_sweeps_cells_and_wait_for_a_first_one(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from mrher.bench.figures import plot_figure

    steps = np.arange(1, 5) * 2500.0

    def cell(label, env, seeds=2):
        return Curves(label, env, steps, np.full((seeds, 4), 0.5), [f"seed{i}" for i in
                                                                    range(seeds)])

    curves = [cell("rher-eps0.05", "Drawer"), cell("mrher", "Drawer"), cell("her", "Drawer"),
              cell("mrher", "FetchPickAndPlace", 5)]
    drawn = {}
    real_savefig = plt.Figure.savefig

    def record(fig, path, *a, **k):  # what each panel shows, then the PNG as usual
        title = fig._suptitle.get_window_extent(fig.canvas.get_renderer())
        inside = fig.bbox.x0 <= title.x0 and title.x1 <= fig.bbox.x1
        drawn[Path(path).name] = ([ax.get_title() for ax in fig.axes],
                                  [[t.get_text() for t in ax.get_legend().get_texts()]
                                   for ax in fig.axes], " ".join(fig.get_suptitle().split()),
                                  inside)
        return real_savefig(fig, path, *a, **k)

    plt.Figure.savefig = record
    try:
        assert plot_figure(curves, "fig5", tmp_path / "fig5.png") == tmp_path / "fig5.png"
        assert plot_figure(curves, "fig4", tmp_path / "fig4.png") == tmp_path / "fig4.png"
        assert plot_figure(curves[:1], "fig4", tmp_path / "none.png") is None  # no cell of it
    finally:
        plt.Figure.savefig = real_savefig
    assert not (tmp_path / "none.png").exists()
    titles, legends, suptitle, fig5_title_inside = drawn["fig5.png"]
    assert titles == ["Drawer"]  # HER is a Figure 3 cell, not one of Figure 5's arms
    assert legends == [["mrher (2 seeds)", "rher-eps0.05 (2 seeds)"]]
    assert "Figure 5" in suptitle and "3 of 5 cells have no complete run yet" in suptitle
    # the one-panel figure's long title is wrapped, not cut off at the edges
    assert fig5_title_inside
    titles, legends, _, fig4_title_inside = drawn["fig4.png"]
    assert fig4_title_inside
    assert titles == ["FetchPickAndPlace", "Drawer"]
    assert legends == [["mrher, n=3 (default) (5 seeds)"], ["mrher, n=3 (default) (2 seeds)"]]
    assert (tmp_path / "fig5.png").read_bytes()[:4] == b"\x89PNG"


def test_push2_rher_code_sweep_sets_rhers_multi_object_settings(tmp_path):
    from conftest import TINY

    jobs = specs.spec("push2-rher-code")
    base = "investigations/push2-rher-code/"
    assert [j.label for j in jobs] == [base + "ddpg", base + "td3", base + "td3-rher-learner"]
    for job in jobs:  # each job's own flags, one tiny epoch
        argv = job.argv(tmp_path) + [*TINY, "--epochs", "1", "--episode-steps", "10"]
        assert main(argv) == 0
        cfg = json.loads((job.run_dir(tmp_path) / "config.json").read_text())
        assert (cfg["sges_actor"], cfg["reach_test"], cfg["explore_decay"],
                cfg["random_guides"], cfg["curriculum_train_all"]) == (
            "curriculum", "moved", True, True, False)
        own = job.argv(tmp_path)  # TINY's batch size comes after the job's 512
        assert cfg["joint_update"] and own[own.index("--batch-size") + 1] == "512"
        assert cfg["terminal_at_goal"]
        assert cfg["learner"] == ("ddpg" if job.label.endswith("ddpg") else "td3")
        faithful = job.label.endswith("rher-learner")  # RHER's TD3 learner as written
        assert (cfg["layers"], cfg["polyak"], cfg["polyak_every"], cfg["actor_penalty"],
                cfg["curriculum_repeat_next"]) == (
            (2, 0.99, "actor_step", "q", True) if faithful
            else (3, 0.95, "trajectory", "action", False))


def test_missing_runs_are_estimated_from_their_pace_else_their_algorithm_on_their_task(tmp_path):
    from mrher.bench.table import missing_cells

    def fake_run(label: str, algo: str, env: str, epochs: int, walls: list[float]) -> None:
        d = tmp_path / label / env / "seed0"
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"algo": algo, "env": env, "epochs": epochs}))
        rows = "".join(f"{i + 1},{w}\n" for i, w in enumerate(walls))
        (d / "progress.csv").write_text("epoch,wall_s\n" + rows)

    # an investigation's rher Push2 run at 60 s an epoch, halfway through its 4 epochs
    fake_run("investigations/x/rher", "rher", "Push2", 4, [60.0, 120.0])
    # a run resumed on a slower machine: 20 s an epoch for 6 epochs, then 100 s for 5
    fake_run("rher", "rher", "FetchPush", 20, [20.0 * i for i in range(1, 7)]
             + [120.0 + 100.0 * i for i in range(1, 6)])
    jobs = [specs.Job("investigations/x/rher", "rher", "Push2", 0),  # its own run: 2 left
            specs.Job("rher", "rher", "Push2", 1, (("epochs", "10"),)),  # none: its algo's
            specs.Job("mrher", "mrher", "Push2", 1, (("epochs", "10"),)),  # nothing measured
            specs.Job("rher", "rher", "FetchPush", 0)]  # in flight: its last 5 epochs' pace
    left = dict(missing_cells(tmp_path, jobs, {"mrher": 30.0}))
    assert list(left.values()) == [2 * 60 / 60, 10 * 60 / 60, 10 * 30 / 60, 9 * 100 / 60]
    assert "2 of 4 epochs left" in next(iter(left))


def test_the_table_names_the_bf16_runs_made_or_resumed_with_bf16_emulated(tmp_path):
    from mrher.bench.table import emulated_bf16_runs

    cpus = {"seed0": {"cpu": "X (AVX512, bf16 native)"},
            "seed1": {"cpu": "X (AVX512, bf16 native)", "resumed_on": ["Y (AVX2, bf16 emulated)"]},
            "seed2": {"cpu": "Y (AVX2, bf16 emulated)"},
            "seed3": {}}  # a record from before the cpu key
    for seed, record in cpus.items():
        d = tmp_path / "mrher" / "FetchPush" / seed
        d.mkdir(parents=True)
        (d / "versions.json").write_text(json.dumps(record))
    seeds = list(cpus)
    c = Curves("mrher", "FetchPush", np.arange(2.0), np.zeros((4, 2)), seeds,
               ["bf16/ftz"] * 4)
    assert emulated_bf16_runs(tmp_path, [c]) == ["mrher FetchPush seed1", "mrher FetchPush seed2"]
    c.numerics = ["fp32/ftz"] * 4  # fp32 is fp32 on every CPU
    assert emulated_bf16_runs(tmp_path, [c]) == []


def test_the_table_names_the_cells_whose_numerics_differ_from_their_tasks_others():
    from mrher.bench.table import numerics_outliers

    def cell(label, env, *numerics):
        n = len(numerics)
        return Curves(label, env, np.arange(2.0), np.zeros((n, 2)),
                      [f"seed{i}" for i in range(n)], list(numerics))

    curves = [cell("her", "FetchPush", "fp32/ieee", "fp32/ieee"),
              cell("rher", "FetchPush", "bf16/ftz", "bf16/ftz"),
              cell("mrher", "FetchPush", "bf16/ftz", "fp32/ftz"),
              cell("iher", "FetchPush", "bf16/ftz"),
              cell("her", "FetchReach", "fp32/ieee")]  # alone on its task: nothing to differ
    assert numerics_outliers(curves) == [
        "her FetchPush: fp32/ieee (most of the task's cells: bf16/ftz)",
        "mrher FetchPush: MIXED bf16/ftz (0); fp32/ftz (1) (most of the task's cells: bf16/ftz)"]
    assert numerics_outliers(curves[1:2] + curves[3:]) == []


def test_a_sweep_leaves_alone_a_run_made_with_another_config(tmp_path, capsys):
    from mrher.bench.table import missing_cells

    job = specs.smoke((0,))[0]  # tiny her FetchPush
    assert [what for _, what in sweep.run_local([job], tmp_path, 1, lambda j, w: None)] == [
        "trained"]
    rows = (job.run_dir(tmp_path) / "progress.csv").read_text()
    assert sweep.config_mismatch(job, tmp_path) == []
    longer = specs.Job(job.label, job.algo, job.env, 0, job.overrides + (("epochs", "5"),))
    assert sweep.config_mismatch(longer, tmp_path) == []  # a resume may extend a run
    changed = specs.Job(job.label, job.algo, job.env, 0, job.overrides + (("random_eps", "0.1"),))
    assert sweep.config_mismatch(changed, tmp_path) == ["--random-eps 0.3 (job: 0.1)"]
    _, what = sweep.execute(changed, tmp_path)
    assert what.startswith("failed") and "--random-eps 0.3 (job: 0.1)" in what
    assert (job.run_dir(tmp_path) / "progress.csv").read_text() == rows  # left as it was
    assert main(["sweep", "smoke", "--root", str(tmp_path), "--seeds", "0", "--dry-run"]) == 0
    assert "her FetchPush seed 0: complete ->" in capsys.readouterr().out
    # the table counts the job as all to do, not as complete
    (left, _), = missing_cells(tmp_path, [changed], {})
    assert "2 of 2 epochs left" in left and "another config" in left


def test_a_dry_run_tells_a_run_to_resume_from_one_to_start(tmp_path):
    job = specs.smoke((0,))[0]  # tiny her FetchPush, 2 epochs
    assert sweep.state(job, tmp_path) == "to run"
    sweep.run_local([job], tmp_path, 1, lambda j, w: None)
    assert sweep.state(job, tmp_path) == "complete"
    cfg = job.run_dir(tmp_path) / "config.json"  # as a run stopped after 2 of its 5 epochs
    cfg.write_text(json.dumps({**json.loads(cfg.read_text()), "epochs": 5}))
    assert (job.run_dir(tmp_path) / "checkpoint.pt").exists()
    assert sweep.state(job, tmp_path) == "resumes at epoch 2 of 5"


def test_a_sweep_leaves_a_run_in_training_to_the_process_training_it(tmp_path):
    job = specs.smoke((0,))[0]
    sweep.run_local([job], tmp_path, 1, lambda j, w: None)
    cfg = job.run_dir(tmp_path) / "config.json"  # 2 of 5 epochs done
    cfg.write_text(json.dumps({**json.loads(cfg.read_text()), "epochs": 5}))
    rows = (job.run_dir(tmp_path) / "progress.csv").read_text()
    with checkpoint.lock(job.run_dir(tmp_path)):  # as a `mrher train` of another sweep holds it
        assert sweep.state(job, tmp_path) == ("in training by another process, at epoch 2 "
                                              "of 5")
        assert sweep.execute(job, tmp_path) == (job, "in training by another process, skipped")
    assert (job.run_dir(tmp_path) / "progress.csv").read_text() == rows
    assert sweep.state(job, tmp_path) == "resumes at epoch 2 of 5"  # the lock is released


def test_the_readmes_two_cube_command_is_the_multi_sweeps_job():
    text = (Path(__file__).parent.parent / "README.md").read_text()
    block = text.split("<!-- multi-object command")[1].split("```")[1]
    readme = shlex.split(block.replace("\\\n", " "))[1:]  # after `mrher`
    job = next(j for j in specs.spec("multi") if (j.algo, j.env, j.seed) == ("mrher", "Push2", 0))
    sweep_argv = [a for a in job.argv(Path("r")) if a != "--no-progress"]
    for flag in ("--seed", "--out"):  # the sweep's own run directory and seed
        i = sweep_argv.index(flag)
        del sweep_argv[i:i + 2]

    def pairs(argv):  # flag -> value (None for a bare flag), order-free
        out, i = {}, 1  # argv[0] is `train`
        while i < len(argv):
            has_value = i + 1 < len(argv) and not argv[i + 1].startswith("--")
            out[argv[i]] = argv[i + 1] if has_value else None
            i += 2 if has_value else 1
        return out

    assert readme[0] == "train" and pairs(readme) == pairs(sweep_argv)


@pytest.mark.parametrize("algo,env", [("mrher", "Push2"), ("rher", "Stack2"), ("her", "Stack2")])
def test_the_multi_sweeps_jobs_train_with_their_own_flags(tmp_path, algo, env):
    from conftest import TINY

    job = next(j for j in specs.spec("multi") if (j.algo, j.env, j.seed) == (algo, env, 0))
    argv = job.argv(tmp_path) + [*TINY, "--epochs", "1", "--episode-steps", "10"]
    assert main(argv) == 0
    cfg = json.loads((job.run_dir(tmp_path) / "config.json").read_text())
    assert (cfg["learner"], cfg["terminal_at_goal"], cfg["joint_update"]) == (
        "td3", True, algo != "her")
    # TINY's sizes are not the job's: a sweep would leave this run alone
    assert "--batch-size 16 (job: 512)" in sweep.config_mismatch(job, tmp_path)


def test_checkpoint_benchmark_counts_what_a_session_commits(tmp_path, monkeypatch):
    import importlib.util
    import sys

    import mrher.buffer
    from conftest import TINY

    monkeypatch.setattr(mrher.buffer, "CHUNK_EPISODES", 2)
    run = tmp_path / "run"
    assert main(["train", "--out", str(run), *TINY, "--algo", "her", "--env", "FetchReach",
                 "--epochs", "3"]) == 0  # 6 episodes: 3 full chunks
    path = Path(__file__).parents[1] / "benchmarks" / "checkpoint.py"
    spec = importlib.util.spec_from_file_location("checkpoint_bench", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    monkeypatch.setattr(sys, "argv", ["checkpoint.py", str(run), "--epochs", "1",
                                      "--out", str(tmp_path / "out")])
    bench.main()
    res = json.loads((tmp_path / "out" / "checkpoint.json").read_text())
    # one epoch (2 episodes) fills one new chunk: format 3 commits it and checkpoint.pt, not
    # the 3 chunks already committed
    assert res["format3_chunks"] == 4
    assert res["format3_session_commit_mb"] < res["format2_session_commit_mb"]
    assert (tmp_path / "out" / "checkpoint.md").read_text().startswith("# Checkpoint cost")
