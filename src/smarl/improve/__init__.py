"""``smarl-improve``: rollout policy improvement over a trained run, distilled by DAgger.

    smarl-improve outputs/runs/<run>                    # one improvement step, 8 DAgger rounds
    smarl-improve outputs/runs/<run> steps=2 rounds=6   # two steps of policy iteration
    smarl-improve outputs/runs/<run> copies=64 out=improve_small
    smarl-improve outputs/runs/<run> steps=2 rounds=6,12 copies=128,512   # per step

Why (``docs/highway.md``, issue 33): on the highway every learner here (MADDPG, M3DDPG, SMARL)
climbs a one-step critic's slope in its own action, and one step of any action is worth less
(0.04) than the critic's errors in the actions (1 or more), so they settle behind the obstacles.
This stage improves the trained actors instead with an evaluation that sees several steps of
real return, for any algorithm's run on an env whose state can be copied and restored:

1. **Choices.** Every ``decision_interval`` (K) steps each role picks one of C choices: a
   constant action from the grid ``linspace(-1, 1, levels)`` per action dimension, held K steps,
   or the *base* policy's own (the run's greedy actors for the first step; the previous step's
   learner for the next).
2. **Rollout labels** (Bertsekas' rollout algorithm; its multiagent form, Bertsekas 2020, picks
   role by role). At a decision state the env's state is copied; for role k each choice is
   held K steps and then every role follows the base for ``horizon`` steps, from the same copy
   and the same branch random stream, while the other roles hold the decisions they take at
   this state for the first K steps (the learners' own in DAgger's rounds; in the rollout
   policy's round the roles pick one by one in hierarchy order, given the picks above and
   the base below). Role k's gain of a choice is its discounted
   return over that window minus that of the base branch (the base's gain is 0). Another
   role's crash does not end a branch: the crashed car stays as a ghost, so a role's own
   later crash counts (``other_crash``); a window that the time limit cuts short is completed
   at the role's last reward, as the learners bootstrap there (:meth:`RolloutLabeller.rollout`).
3. **The learner** per role: an MLP of the role's observation (``head=entities``: one encoder
   shared by the observation's entities first, :class:`EntityHead`) that regresses all C gains
   (clipped to +-``gain_clip``; cost-sensitive, so a crashing choice weighs more than a
   near-tie) and picks the best choice where it beats the base by ``margin``, else the base.
4. **DAgger** (Ross et al. 2011). Round 0 drives by the rollout labels; every later round drives
   by the learners alone, labels every decision state they visit, adds them to the data and
   refits. A learner fitted only on the rollout policy's states is no better than the base;
   fitted on its own states it keeps most of the rollout's gain.

The folder ``<run>/<out>/`` receives ``rounds.csv`` (one row per fit: labels, loss, regret,
the round's wall time and the learner's greedy evaluation per role), ``step_<s>.pt`` (the
learners of step s), ``labels_<s>.pt`` (step s's DAgger data: per role the observations and
the C gains, rounds in order, their counts in ``rounds.csv``), ``progress.pt`` (what a killed
run resumes from, after every round) and ``summary.json``.
This is beyond the thesis, which learns from one-step critics alone.

The package, one idea a module: :mod:`~smarl.improve.config` (the settings),
:mod:`~smarl.improve.policy` (the choice policy), :mod:`~smarl.improve.rollout` (labels and
episodes), :mod:`~smarl.improve.learners` (the heads and their fit),
:mod:`~smarl.improve.loop` (the policy iteration, loading it back), :mod:`~smarl.improve.cli`.
"""

from __future__ import annotations

from smarl.improve.cli import main, parse_args
from smarl.improve.config import PER_STEP, ImproveConfig, improve_config, improve_schema
from smarl.improve.learners import (
    ENTITY_ENCODER,
    EntityHead,
    MeanHead,
    choice_head,
    fit_head,
    learner_heads,
)
from smarl.improve.loop import (
    RoundsLog,
    check_improvable,
    improve,
    is_improved,
    load_improved,
    load_run,
)
from smarl.improve.policy import (
    BASE,
    Actor,
    ChoicePolicy,
    action_grid,
    follow_vehicles,
    greedy_choice_policy,
    pick,
)
from smarl.improve.rollout import EpisodeResult, RolloutLabeller, require_state_copy, run_episode

__all__ = [
    "Actor",
    "BASE",
    "ChoicePolicy",
    "ENTITY_ENCODER",
    "EntityHead",
    "EpisodeResult",
    "ImproveConfig",
    "MeanHead",
    "PER_STEP",
    "RolloutLabeller",
    "RoundsLog",
    "action_grid",
    "check_improvable",
    "choice_head",
    "fit_head",
    "follow_vehicles",
    "greedy_choice_policy",
    "improve",
    "improve_config",
    "improve_schema",
    "is_improved",
    "learner_heads",
    "load_improved",
    "load_run",
    "main",
    "parse_args",
    "pick",
    "require_state_copy",
    "run_episode",
]
