# smarl: root config. algo/env/schedule come from their groups; the runner's keys from the
# schema (smarl.config.Config: types, allowed keys, defaults). The env group brings its preset
# (conf/preset/<env>.yaml: runner and algo keys for every algorithm), which changes the
# defaults; the command line and +experiment= variants win over both.
defaults:
  - smarl_schema
  - _self_
  - algo: maddpg
  - env: market
  - schedule: static
  - improve: null   # improve=rollout: smarl-improve after training (conf/improve/rollout.yaml)

# The runner's settings and their defaults live in one place, the schema (smarl.config.Config,
# each key commented there); `smarl-run --cfg job` prints the composed values.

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
