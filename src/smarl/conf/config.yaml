# smarl: root config. Runner settings here; algo/env/schedule come from their groups.
# Schema (types, allowed keys): smarl.config.Config.
# This file's own values come first (_self_), so that the env group, which brings its preset
# (conf/preset/<env>.yaml: runner and algo keys for every algorithm), can change them; the
# command line and +experiment= variants win over both.
defaults:
  - smarl_schema
  - _self_
  - algo: maddpg
  - env: market
  - schedule: static
  - improve: null   # improve=rollout: smarl-improve after training (conf/improve/rollout.yaml)

seed: 0
device: cpu
total_steps: 20000        # environment steps, counting every copy
num_envs: 64              # copies simulated together
batch_size: 256
buffer_size: 100000
warmup_steps: 1000        # no updates before this; acting as warmup_actions says
warmup_actions: uniform   # uniform random actions | policy: the untrained policies with their noise
updates_per_step: 0.25    # gradient updates per environment step
eval_interval: 5000       # 0 = only at the end
eval_episodes: 16
log_interval: 1000
checkpoint_interval: 0    # 0 = only at the end
keep_checkpoints: 3
progress: null            # null = progress bar only on a terminal
torch_threads: 1         # small nets and batched envs are fastest on one thread here; 0 = torch default
resume: null              # smarl-run resume=<run folder>: continue that run in place (docs/running.md)

hydra:
  # microseconds in the folder names: runs launched together in one second get folders of
  # their own (a fresh run also refuses a folder that holds one: runner.claim_run_dir)
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S-%f}_${algo.name}_${env.name}_s${seed}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S-%f}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [hydra.run.dir, hydra.sweep.dir]
