import pytest
import torch

from smarl.buffer import ReplayBuffer
from smarl.envs.base import EnvSpec

SPEC = EnvSpec(obs_dims=(2, 3), act_dims=(1, 2), levels=(0, 1), episode_length=5)


def add_rows(buf, start, b):
    values = torch.arange(start, start + b, dtype=torch.float32).unsqueeze(1)
    buf.add(
        [values.expand(b, 2), values.expand(b, 3) + 0.5],
        [values.expand(b, 1), -values.expand(b, 2)],
        values.expand(b, 2) * 10,
        [values.expand(b, 2) + 1, values.expand(b, 3) + 1.5],
        values.squeeze(1) % 2 == 0,
    )


def test_rows_keep_their_fields_together_and_wrap():
    buf = ReplayBuffer(SPEC, capacity=5)
    add_rows(buf, 0, 3)
    add_rows(buf, 3, 4)  # wraps: rows 0..1 overwritten by 5, 6
    assert len(buf) == 5 and buf.pos == 2
    stored = sorted(buf.obs[:, 0].tolist())
    assert stored == [2.0, 3.0, 4.0, 5.0, 6.0]
    batch = buf.sample(64)
    key = batch.obs[0][:, 0]
    torch.testing.assert_close(batch.obs[1][:, 0], key + 0.5)
    torch.testing.assert_close(batch.act[0][:, 0], key)
    torch.testing.assert_close(batch.act[1][:, 1], -key)
    torch.testing.assert_close(batch.reward[:, 1], key * 10)
    torch.testing.assert_close(batch.next_obs[0][:, 1], key + 1)
    torch.testing.assert_close(batch.done, (key % 2 == 0).float().unsqueeze(1).expand(-1, 2))
    assert batch.next_role is None and batch.size == 64


def test_sampling_is_seeded():
    a, b, c = (
        ReplayBuffer(SPEC, 50, generator=torch.Generator().manual_seed(seed)) for seed in (3, 3, 4)
    )
    for buf in (a, b, c):
        add_rows(buf, 0, 40)
    first = a.sample(16).obs[0]
    torch.testing.assert_close(first, b.sample(16).obs[0])
    # the seed is used: another seed draws other rows (a buffer that ignored ``generator``
    # would draw the same rows from the default generator for every seed)
    assert not torch.equal(first, c.sample(16).obs[0])


def test_role_based_buffer_requires_and_stores_next_role():
    spec = EnvSpec(
        obs_dims=(2, 2), act_dims=(1, 1), levels=(0, 1), episode_length=5, role_based=True
    )
    buf = ReplayBuffer(spec, 10)
    obs = [torch.zeros(3, 2)] * 2
    act = [torch.zeros(3, 1)] * 2
    with pytest.raises(ValueError, match="next_role"):
        buf.add(obs, act, torch.zeros(3, 2), obs, torch.zeros(3, dtype=torch.bool))
    roles = torch.tensor([[0, 1], [1, 0], [1, 0]])
    buf.add(obs, act, torch.zeros(3, 2), obs, torch.zeros(3, dtype=torch.bool), roles)
    torch.testing.assert_close(buf.gather(torch.arange(3)).next_role, roles)


def test_state_dict_round_trip():
    buf = ReplayBuffer(SPEC, 8, generator=torch.Generator().manual_seed(5))
    add_rows(buf, 0, 6)
    for _ in range(3):  # move the sampling generator off its seed: its state must travel too
        buf.sample(5)
    other = ReplayBuffer(SPEC, 8)
    other.load_state_dict(buf.state_dict())
    assert other.pos == buf.pos and len(other) == len(buf)
    for _ in range(3):
        torch.testing.assert_close(other.sample(5).obs[1], buf.sample(5).obs[1])
