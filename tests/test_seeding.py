"""A seed fixes everything: the same seed gives the same summary and TensorBoard curves, another
seed other ones."""

import json

from conftest import learning_curves, stable

from smarl.runner import train

FAST = [
    "total_steps=1536",
    "warmup_steps=512",
    "num_envs=64",
    "batch_size=64",
    "eval_interval=512",
    "progress=false",
    "updates_per_step=0.05",
]


def test_same_seed_same_summary_different_seed_different(compose, tmp_path):
    runs = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        s = train(compose(["algo=smarl", f"seed={seed}", *FAST]), tmp_path / name)
        on_disk = json.loads((tmp_path / name / "summary.json").read_text())
        assert stable(on_disk) == stable(s)
        runs[name] = s
    # everything but the clock and process fields: returns, losses, quantities, counters
    assert stable(runs["a"]) == stable(runs["b"])
    assert runs["a"]["losses"]["critic_loss"]
    curves = learning_curves(tmp_path / "a")
    assert any(t.startswith("eval/return/") for t in curves) and any(
        t.startswith("train/") for t in curves
    ), sorted(curves)
    assert learning_curves(tmp_path / "b") == curves
    assert runs["a"]["eval"]["info"]["quantities"] != runs["c"]["eval"]["info"]["quantities"]
    assert learning_curves(tmp_path / "c") != curves
    assert (tmp_path / "a" / "checkpoints").is_dir()
