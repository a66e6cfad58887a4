"""The learners: per role a network from the observation to every choice's gain (an MLP, an
:class:`EntityHead`, or the :class:`MeanHead` of several), fitted by :func:`fit_head`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor, nn

from smarl.config import ConfigError
from smarl.envs.base import EnvSpec
from smarl.improve.config import ImproveConfig
from smarl.improve.policy import pick


def choice_head(
    obs_dim: int,
    n_choices: int,
    hidden: Sequence[int],
    entity_block: tuple[int, int, int] | None = None,
) -> nn.Module:
    """The learner of one role: an MLP from its observation to every choice's gain, or, given
    the observation's ``entity_block``, an :class:`EntityHead`."""
    if entity_block is not None:
        return EntityHead(obs_dim, n_choices, hidden, entity_block)
    layers, width = _relu_layers(obs_dim, hidden)
    return nn.Sequential(*layers, nn.Linear(width, n_choices))


def _relu_layers(width: int, hidden: Sequence[int]) -> tuple[list[nn.Module], int]:
    """Linear + ReLU layers from ``width`` through ``hidden``, and the last width."""
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]
        width = h
    return layers, width


ENTITY_ENCODER = (64, 32)  # the shared encoder's layers; its last is each entity's code


class EntityHead(nn.Module):
    """A learner whose observation holds ``count`` entities of ``width`` features from
    ``offset`` (``EnvSpec.entity_block``): one encoder, shared by all entities, maps each to a
    code, and an MLP maps the rest of the observation with the codes, in entity order, to the
    gains. What it learns of one entity (a gap, a closing speed) holds for the others; the
    codes stay in order, so which lane an obstacle is in still counts."""

    def __init__(
        self,
        obs_dim: int,
        n_choices: int,
        hidden: Sequence[int],
        entity_block: tuple[int, int, int],
    ) -> None:
        super().__init__()
        self.offset, self.count, self.width = entity_block
        layers, width = _relu_layers(self.width, ENTITY_ENCODER)
        self.encoder = nn.Sequential(*layers)
        rest = obs_dim - self.count * self.width
        self.mlp = choice_head(rest + self.count * width, n_choices, hidden)

    def forward(self, obs: Tensor) -> Tensor:
        end = self.offset + self.count * self.width
        entities = obs[:, self.offset : end].reshape(len(obs), self.count, self.width)
        codes = self.encoder(entities).flatten(1)
        return self.mlp(torch.cat([obs[:, : self.offset], codes, obs[:, end:]], dim=1))


class MeanHead(nn.Module):
    """Several learners of one role whose predicted gains are averaged: the mean of
    independent fits, whose errors partly cancel (:func:`fit_head` fits each member)."""

    def __init__(self, members: Sequence[nn.Module]) -> None:
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, obs: Tensor) -> Tensor:
        return torch.stack([member(obs) for member in self.members]).mean(0)


def fit_head(
    head: nn.Module, obs: Tensor, gains: Tensor, cfg: ImproveConfig, generator: torch.Generator
) -> dict[str, float]:
    """Regress all C gains (clipped) by MSE, each member of a :class:`MeanHead` on its own
    batches; returns the final batch loss (members' mean), the agreement with the labels' own
    picks and the regret (label gain of the label's pick minus of the fit's)."""
    target = gains.clamp(-cfg.gain_clip, cfg.gain_clip)
    members = head.members if isinstance(head, MeanHead) else [head]
    losses = []
    for member in members:
        opt = torch.optim.Adam(member.parameters(), lr=cfg.lr)
        loss = torch.zeros(())
        for _ in range(cfg.fit_steps):
            idx = torch.randint(len(obs), (cfg.batch_size,), generator=generator)
            loss = (member(obs[idx]) - target[idx]).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        losses.append(loss.detach())
    loss = torch.stack(losses).mean()
    with torch.no_grad():
        labels, mine = pick(gains, cfg.margin), pick(head(obs), cfg.margin)
        column = lambda d: (d % gains.shape[1])[:, None]  # noqa: E731 (BASE -> the last column)
        regret = gains.gather(1, column(labels)) - gains.gather(1, column(mine))
    return {
        "loss": loss.item(),
        "agreement": float((labels == mine).float().mean()),
        "regret": float(regret.mean()),
    }


def learner_heads(
    spec: EnvSpec, n_choices: Sequence[int], cfg: ImproveConfig, saved: Any = None, step: int = 0
) -> list[nn.Module]:
    """One learner per role (``cfg.head``, ``cfg.hidden``; a :class:`MeanHead` of step
    ``step``'s ``cfg.ensemble`` of them if more than one), or loaded from ``saved``, each state
    with its own number of members (a step fitted with other settings, e.g. a redone step's)."""
    if cfg.head == "entities" and spec.entity_block is None:
        raise ConfigError(
            "head=entities needs an env whose observation has an entity block "
            "(EnvSpec.entity_block, e.g. the highway's); this env's has none: use head=mlp"
        )
    block = spec.entity_block if cfg.head == "entities" else None
    members = [cfg.at_step("ensemble", step)] * spec.n_roles
    if saved is not None:
        members = [_members(state) for state in saved]
    heads = []
    for o, c, m in zip(spec.obs_dims, n_choices, members, strict=True):
        learners = [choice_head(o, c, cfg.hidden, block) for _ in range(m)]
        heads.append(learners[0] if m == 1 else MeanHead(learners))
    for head, state in zip(heads, saved or [], strict=False):  # saved: None or one per role
        head.load_state_dict(state)
    return heads


def _members(state: dict[str, Tensor]) -> int:
    """How many heads a saved learner's state holds (a :class:`MeanHead`'s ``members.<i>.``)."""
    indices = {int(key.split(".")[1]) for key in state if key.startswith("members.")}
    return len(indices) or 1
