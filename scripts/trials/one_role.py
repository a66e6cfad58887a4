"""Issue 33 probe: does distillation fail on highway_easy because two learners move together?

Runs smarl-improve over a two-car run with only one role improving: the other role's learner
is held at "keep the base" (its head's last layer zeroed, never fitted), so from round 1 on it
drives by its base actor and every label of the improving role is given that fixed partner.
If the one learner keeps its rollouts' gain, the two-learner coupling is what fails; if not,
the one role's own labels are too hard to fit.

    python scripts/trials/one_role.py /work/hw/easy_maddpg_s0 0 steps=2 rounds=8 out=leader_only
"""

import sys

import torch

import smarl.improve
from smarl.improve import main

improving = int(sys.argv[2])
real_fit = smarl.improve.fit_head
calls = {"n": 0}


def fit_one_role(head, obs, gains, cfg, generator):
    role = calls["n"] % 2  # fit_head is called once per role, in role order, every round
    calls["n"] += 1
    if role == improving:
        return real_fit(head, obs, gains, cfg, generator)
    with torch.no_grad():  # output 0 for every choice: no choice beats the base by the margin
        head[-1].weight.zero_()
        head[-1].bias.zero_()
    return {"loss": 0.0, "agreement": 0.0, "regret": 0.0}


smarl.improve.fit_head = fit_one_role
main([sys.argv[1], *sys.argv[3:]])
