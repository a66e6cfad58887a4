"""Resuming on an accelerator: checkpoints are read onto the CPU (``map_location="cpu"``, which
the generators' ``set_state`` needs), so every restored tensor that the run keeps using must go
back to the run's device. Checked with the ``meta`` device, which needs no GPU: a state left on
the CPU is caught here instead of at the first step after a resume on CUDA."""

import torch
from torch import nn

from smarl.exploration import AdaptiveParameterNoise
from smarl.nstep import NStepWindow, StepRecord
from smarl.runner import MetricAccumulator

META = torch.device("meta")


def test_parameter_noise_directions_follow_their_actor():
    cpu_actors = nn.ModuleList([nn.Linear(3, 2), nn.Linear(2, 1)])
    noise = AdaptiveParameterNoise(cpu_actors, 0.1, 0.2, 1.01, 5, torch.Generator().manual_seed(0))
    noise.begin_step()
    for role, dim in enumerate((3, 2)):
        noise.action(role, cpu_actors[role], torch.zeros(4, dim))
    state = noise.state_dict()
    meta_actors = nn.ModuleList([nn.Linear(3, 2, device=META), nn.Linear(2, 1, device=META)])
    restored = AdaptiveParameterNoise(meta_actors, 0.1, 0.2, 1.01, 5, torch.Generator())
    restored.load_state_dict(state)
    devices = {v.device for xi in restored.xi for v in xi.values()}
    assert devices == {META}


def test_nstep_window_restores_onto_the_run_device():
    window = NStepWindow(3, gamma=0.9)
    step = StepRecord(
        obs=[torch.zeros(2, 1)],
        act=[torch.zeros(2, 1)],
        reward=torch.zeros(2, 1),
        next_obs=[torch.zeros(2, 1)],
        terminated=torch.zeros(2, 1, dtype=torch.bool),
        ended=torch.zeros(2, dtype=torch.bool),
        next_role=None,
    )
    window.push(step)
    restored = NStepWindow(3, gamma=0.9)
    restored.load_state_dict(window.state_dict(), META)
    (record,) = restored.window
    assert record.reward.device == META and record.obs[0].device == META
    assert record.next_role is None


def test_metric_window_restores_onto_the_run_device():
    metrics = MetricAccumulator()
    metrics.add({"critic_loss": torch.tensor(1.0)})
    restored = MetricAccumulator()
    restored.load_state_dict(metrics.state_dict(), META)
    assert [v.device for v in restored.values["critic_loss"]] == [META]
