"""smarl-eval and smarl-plot end to end on a tiny multirun: 2 algorithms x 2 seeds."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from smarl.evaluate import evaluate_checkpoint
from smarl.evaluate import main as smarl_eval
from smarl.plot import main as smarl_plot
from smarl.runner import train

BIN = Path(sys.executable).parent  # the console scripts installed with the package
TINY = [
    "total_steps=1280",
    "num_envs=64",
    "warmup_steps=320",
    "batch_size=64",
    "updates_per_step=0.05",
    "eval_interval=320",
    "eval_episodes=4",
    "log_interval=320",
    "progress=false",
]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("multirun")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "smarl.cli",
            "-m",
            "algo=maddpg,smarl",
            "seed=0,1",
            *TINY,
            f"hydra.sweep.dir={folder}",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return folder


def summaries(sweep: Path) -> dict[tuple[str, int], dict]:
    found = {}
    for path in sweep.glob("*/summary.json"):
        summary = json.loads(path.read_text())
        found[(summary["algo"], summary["seed"])] = summary
    return found


def test_plot_figure_and_final_return_table(sweep):
    done = subprocess.run([BIN / "smarl-plot", sweep], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "4 runs in 2 groups" in done.stdout
    figure = sweep / "plots" / "eval_return.png"
    with Image.open(figure) as image:
        assert image.format == "PNG" and image.size[0] > 600 and image.size[1] > 300
        image.verify()

    rows = list(csv.DictReader(open(sweep / "plots" / "final_eval_return.csv")))
    assert [(r["group"], r["role"], r["level"]) for r in rows] == [
        ("algo=maddpg", "firm0_L0", "0"),
        ("algo=maddpg", "firm1_L1", "1"),
        ("algo=smarl", "firm0_L0", "0"),
        ("algo=smarl", "firm1_L1", "1"),
    ]
    runs = summaries(sweep)
    for row in rows:
        assert row["runs"] == "2" and row["seeds"] == "0 1"
        k = int(row["level"])  # the role index equals its level here
        # TensorBoard keeps float32: the final points are the summaries' final evaluations.
        finals = np.array(
            [runs[(row["algo.name"], s)]["eval"]["return_mean"][k] for s in (0, 1)],
            dtype=np.float32,
        ).astype(np.float64)
        assert float(row["final_mean"]) == pytest.approx(finals.mean(), rel=1e-12, abs=1e-15)
        assert float(row["final_std"]) == pytest.approx(finals.std(ddof=1), rel=1e-9, abs=1e-15)

    table = (sweep / "plots" / "final_eval_return.md").read_text().splitlines()
    assert sum(line.startswith("| algo=") for line in table) == 4


def test_figures_and_tables_regenerate_from_the_curves_csv(sweep, tmp_path):
    """The committed curves (``curves_eval_return.csv`` and its ``_runs.json``) give the same
    groups, final table and curves without the run folders."""
    from smarl.plot import plot_folder

    first = plot_folder(sweep, tmp_path / "from_runs")
    curves = first["curves"]
    assert curves.read_text().splitlines()[0] == "run,role,level,step,value"
    again = plot_folder(curves, tmp_path / "from_csv")
    for key in ("markdown", "csv", "curves"):
        assert again[key].read_text() == first[key].read_text(), key
    assert again["figure"].is_file() and (again["groups"], again["runs"]) == (2, 4)
    twice = plot_folder([curves, again["curves"]], tmp_path / "twice")
    assert twice["runs"] == 4  # a run found in two files is one run


def test_label_keys_name_a_group_even_where_every_run_agrees(sweep, tmp_path):
    from smarl.plot import plot_folder

    result = plot_folder(sweep, tmp_path, label_keys=["algo.gamma"])
    labels = sorted({row["group"] for row in result["rows"]})
    assert labels == ["algo.gamma=0.95, algo=maddpg", "algo.gamma=0.95, algo=smarl"]


def test_schedule_and_render_keys_do_not_name_groups_where_they_change_nothing():
    """MADDPG's config carries the default schedule, which it does not read: beside SMARL
    linear its legend says algo=maddpg, not "algo=maddpg, schedule=static"; env.render_* keys
    are display settings and name no group."""
    from smarl.plot import RunData, make_groups

    def run(name: str, algo: str, schedule: str) -> RunData:
        # render settings changed between these runs: display only, they name no group
        render = len(name)
        config = {"algo.name": algo, "schedule.name": schedule, "env.render_x": render, "seed": 0}
        return RunData(Path(name), config, ["leader"], [0])

    runs = [
        run("a", "maddpg", "static"),
        run("bb", "m3ddpg", "static"),
        run("c", "smarl", "linear"),
    ]
    _, groups = make_groups(runs)
    assert [g.label for g in groups] == [
        "algo=maddpg",
        "algo=m3ddpg",
        "algo=smarl, schedule=linear",
    ]
    # the implicit response's guard is inert on the policy path: a changed default names no
    # group there, and it does name one between implicit runs
    guard = "algo.implicit_max_newton_step"
    for index, value in enumerate((None, 0.1, None)):
        runs[index].config |= {"algo.follower_response": "policy", guard: value}
    assert [g.label for g in make_groups(runs)[1]][2] == "algo=smarl, schedule=linear"
    for index, value in enumerate((None, 0.1, 0.3)):
        runs[index].config |= {
            "algo.name": "smarl",
            "schedule.name": "linear",
            "algo.follower_response": "implicit",
            guard: value,
        }
    assert [g.label for g in make_groups(runs)[1]] == [f"{guard}={v}" for v in (None, 0.1, 0.3)]


def test_diagnostics_table_averages_the_leaders_diagnostics_over_training_and_seeds(sweep):
    """Tables 4.1/4.2: only SMARL logs L_p, L_f, g_p, g_f; checked against the raw scalars."""
    import csv

    from smarl.plot import DIAGNOSTICS, diagnostics_table, find_runs, load_run

    result = diagnostics_table(sweep, sweep / "diag")
    assert result["groups"] == 1 and result["runs"] == 4
    (row,) = list(csv.DictReader(open(result["csv"])))
    assert row["algo.name"] == "smarl" and row["runs"] == "2" and row["agents"] == "2"
    runs = [r for r in map(load_run, find_runs(sweep)) if r.config["algo.name"] == "smarl"]
    for name in DIAGNOSTICS:  # the leader is firm0 (level 0)
        per_seed = [r.scalars[f"train/{name}/{r.roles[0]}"].values.mean() for r in runs]
        assert float(row[f"{name}_mean"]) == pytest.approx(np.mean(per_seed), rel=1e-6)
    per_run = {r["seed"]: r for r in csv.DictReader(open(result["runs_csv"]))}
    for run in runs:
        mine = per_run[str(run.config["seed"])]
        lp, lf = (run.scalars[f"train/{n}/{run.roles[0]}"].values for n in ("L_p", "L_f"))
        assert float(mine["L_p"]) == pytest.approx(lp.mean(), rel=1e-6)
        assert float(mine["L_f_above_L_p"]) == pytest.approx(np.mean(lf > lp))
    assert "‖g_f‖₁" in result["markdown"].read_text()
    # the run folders given one by one: the same table
    again = diagnostics_table(find_runs(sweep), sweep / "diag_each")
    assert again["csv"].read_text() == result["csv"].read_text()


def test_eval_reproduces_the_runs_final_evaluation(sweep, capsys):
    run_dir = next(p.parent for p in sweep.glob("*/summary.json") if "smarl" in p.parent.name)
    summary = json.loads((run_dir / "summary.json").read_text())
    result = evaluate_checkpoint(run_dir, episodes=4)
    assert result["return_mean"] == summary["eval"]["return_mean"]
    assert result["info"] == summary["eval"]["info"]
    assert result["env_steps"] == 1280

    done = subprocess.run(
        [BIN / "smarl-eval", run_dir, "episodes=3"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "3 deterministic episodes" in done.stdout
    assert "return firm0_L0:" in done.stdout and "± " in done.stdout
    assert "stackelberg: [54.0, 27.0]" in done.stdout

    with pytest.raises(SystemExit) as exited:
        smarl_eval([str(run_dir), f"gif={sweep / 'x.gif'}"])
    assert exited.value.code == 2 and not (sweep / "x.gif").exists()
    assert "env 'market' does not render, so gif= is not available" in capsys.readouterr().err


def test_eval_writes_a_gif_of_a_particle_episode(compose, tmp_path):
    overrides = [
        "env=predator_prey",
        "total_steps=80",
        "num_envs=4",
        "warmup_steps=40",
        "batch_size=16",
        "eval_episodes=2",
        "progress=false",
    ]
    train(compose(overrides), tmp_path / "run")
    checkpoint = next((tmp_path / "run" / "checkpoints").glob("step_*.pt"))
    result = evaluate_checkpoint(checkpoint, episodes=2, gif=tmp_path / "episode.gif", fps=20)
    assert result["gif_frames"] == 75  # the start and every step but the last (75-step episode)
    with Image.open(tmp_path / "episode.gif") as image:
        assert image.format == "GIF" and image.size == (400, 400) and image.n_frames > 10
        total_ms = 0
        for frame in range(image.n_frames):  # Pillow merges repeated frames, adding durations
            image.seek(frame)
            total_ms += image.info["duration"]
    assert total_ms == 75 * 50
    # scale=: every frame enlarged (nearest neighbour); the default leaves 400 px frames as they are
    evaluate_checkpoint(checkpoint, episodes=2, gif=tmp_path / "big.gif", fps=20, scale=2)
    with Image.open(tmp_path / "big.gif") as image:
        assert image.size == (800, 800)


def test_eval_changes_env_settings_on_request(compose, tmp_path, capsys):
    """``env.KEY=VALUE``: the saved env settings changed for one evaluation (here the highway's
    render view: its GIF narrows); an unknown key is one clear line."""
    overrides = ["env=highway_easy", "total_steps=80", "num_envs=4", "warmup_steps=40"]
    train(compose([*overrides, "batch_size=16", "eval_episodes=2", "progress=false"]), tmp_path)
    checkpoint = next((tmp_path / "checkpoints").glob("step_*.pt"))
    evaluate_checkpoint(checkpoint, episodes=1, gif=tmp_path / "default.gif")
    with Image.open(tmp_path / "default.gif") as image:
        assert image.size == (1000, 115)  # 100 m at 10 px/m: a car is 24 x 12 px
    narrow = ["env.render_view_ahead=10"]
    evaluate_checkpoint(
        checkpoint, episodes=1, gif=tmp_path / "narrow.gif", scale=1, env_overrides=narrow
    )
    with Image.open(tmp_path / "narrow.gif") as image:
        assert image.size == (500, 115)
    easy = evaluate_checkpoint(checkpoint, episodes=2)
    hard = evaluate_checkpoint(checkpoint, episodes=2, env_overrides=["env.obstacle_offset=0.625"])
    assert hard["return_mean"] != easy["return_mean"]  # the obstacles moved, so did the cars
    with pytest.raises(SystemExit) as exited:
        smarl_eval([str(checkpoint), "episodes=1", "env.no_such_setting=1"])
    assert exited.value.code == 2
    assert "'env.no_such_setting=1': not an env setting of this run" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:  # fewer observed obstacles: smaller observations
        smarl_eval([str(checkpoint), "episodes=1", "env.n_observed_obstacles=2"])
    err = capsys.readouterr().err
    assert exited.value.code == 2 and err.count("\n") == 1
    assert "the saved policies do not fit the env with env.n_observed_obstacles=2" in err


def test_default_gif_scale_enlarges_small_frames():
    from smarl.evaluate import GIF_MAX_WIDTH, GIF_MIN_HEIGHT, gif_scale

    assert gif_scale(400) == 1 and gif_scale(GIF_MIN_HEIGHT) == 1
    assert gif_scale(58) == 5 and 58 * gif_scale(58) >= GIF_MIN_HEIGHT
    assert gif_scale(115, 1000) == 1  # the highway's 1000 x 115 frame is wide enough
    assert gif_scale(58, 500) == 2 and 500 * gif_scale(58, 500) <= GIF_MAX_WIDTH
    assert gif_scale(1) == 8  # capped


def test_bad_input_is_one_clear_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exited:
        smarl_plot([str(tmp_path)])
    assert exited.value.code == 2 and "no run folders" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:
        smarl_eval([str(tmp_path / "none.pt")])
    assert exited.value.code == 2 and "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="unknown argument 'episode=3'"):
        smarl_eval([str(tmp_path), "episode=3"])
    with pytest.raises(SystemExit, match="episodes='x' is not a valid int"):
        smarl_eval([str(tmp_path), "episodes=x"])


def test_run_folders_are_found_in_the_sweeps_order(tmp_path):
    """Hydra numbers a sweep's jobs 0, 1, ..., 10, 11: found as numbered, not as text sorts
    them (10 before 2), so a static group's alphas and the schedules keep the sweep's order."""
    from smarl.plot import find_runs

    for number in (0, 1, 2, 10, 11):
        job = tmp_path / f"{number}_algo=smarl,seed={number % 3}"
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "config.yaml").write_text("seed: 0\n")
        (job / "tb").mkdir()
    found = [p.name.split("_")[0] for p in find_runs(tmp_path)]
    assert found == ["0", "1", "2", "10", "11"]


def test_runs_with_a_label_are_grouped_and_named_by_it_alone():
    """A comparison across sweeps (thesis.py's compare/) names its groups: the settings that
    differ between them (follower_norm, follower_scale, ...) would crowd the legend."""
    from smarl.plot import LABEL, RunData, make_groups

    def run(name: str, label: str, norm: str, seed: int) -> RunData:
        config = {"algo.follower_norm": norm, "seed": seed, LABEL: label}
        return RunData(Path(name), config, ["leader"], [0])

    runs = [run("a", "MADDPG", "unit", 0), run("b", "SMARL exact", "none", 0)]
    runs.append(run("c", "MADDPG", "unit", 1))
    keys, groups = make_groups(runs)
    assert keys == [LABEL] and [g.label for g in groups] == ["MADDPG", "SMARL exact"]
    assert [len(g.runs) for g in groups] == [2, 1]
