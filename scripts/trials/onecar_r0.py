import sys
import torch
from smarl.improve import ChoicePolicy, ImproveConfig, RolloutLabeller, action_grid, load_run, run_episode
from smarl.runner import make_env
torch.set_num_threads(1)
cfg = ImproveConfig()
run_cfg, env, algo, _ = load_run(sys.argv[1], cfg.copies)
grids = [action_grid(d, cfg.levels) for d in env.spec.act_dims]
policy = ChoicePolicy(lambda o: algo.act(o, explore=False), grids, cfg.decision_interval, cfg.margin)
labeller = RolloutLabeller(env, lambda n: make_env(run_cfg, n), policy, 0, cfg)
ep = run_episode(env, policy, seed=0, labeller=labeller, follow_labels=True)
print("drove", ep.returns, ep.terminated)
n = len(ep.obs[0])
torch.save({"step": 0, "rows": [{"step": 1, "labels": n}], "data": {"obs": ep.obs, "gains": ep.gains}}, sys.argv[2] + "/progress.pt")
