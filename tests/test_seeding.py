import json

from smarl.runner import train

FAST = [
    "total_steps=1536",
    "warmup_steps=512",
    "num_envs=64",
    "batch_size=64",
    "eval_interval=0",
    "progress=false",
    "updates_per_step=0.05",
]


def test_same_seed_same_summary_different_seed_different(compose, tmp_path):
    runs = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        s = train(compose(["algo=smarl", f"seed={seed}", *FAST]), tmp_path / name)
        on_disk = json.loads((tmp_path / name / "summary.json").read_text())
        assert on_disk["eval"] == s["eval"]
        runs[name] = s
    assert runs["a"]["eval"] == runs["b"]["eval"]
    assert runs["a"]["eval"]["info"]["quantities"] != runs["c"]["eval"]["info"]["quantities"]
    assert (tmp_path / "a" / "checkpoints").is_dir()
    assert list((tmp_path / "a" / "tb").glob("events.out.tfevents.*"))
