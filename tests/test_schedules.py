"""Alpha schedules against the formulas of SPEC 3.4 at p = 0, 0.25, 0.5, 1, 1.5."""

import math

import pytest
import torch

from smarl.config import ConfigError, ScheduleConfig
from smarl.registry import SCHEDULES, UnknownNameError
from smarl.schedules import AdaptiveConfig, StaticConfig, make_schedule

T = 1000
P = [0.0, 0.25, 0.5, 1.0, 1.5]
EXPECTED = {
    "linear": [0.0, 0.25, 0.5, 1.0, 1.0],
    "exp": [math.exp(1 - 1 / 1e-4), math.exp(1 - 16), math.exp(1 - 4), 1.0, 1.0],
    "log": [
        0.0,
        1 - math.exp(-0.375),
        1 - math.exp(-0.75),
        1 - math.exp(-1.5),
        1 - math.exp(-2.25),
    ],
    "step": [0.0, 0.25, 0.5, 1.0, 1.0],
    "sigmoid": [
        1 / (1 + math.exp(7.5)),
        1 / (1 + math.exp(3.75)),
        0.5,
        1 / (1 + math.exp(-7.5)),
        1 / (1 + math.exp(-15)),
    ],
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_schedule_values(name):
    schedule = make_schedule(ScheduleConfig(name=name), total_steps=T)
    for p, expected in zip(P, EXPECTED[name], strict=True):
        assert schedule(int(p * T)) == pytest.approx(expected, rel=1e-12, abs=1e-300), (name, p)


def test_step_fifths_and_log_at_one():
    step = make_schedule(ScheduleConfig(name="step"), total_steps=T)
    assert [step(t) for t in (0, 199, 200, 399, 400, 600, 799, 800, 999, 1000)] == [
        0,
        0,
        0.25,
        0.25,
        0.5,
        0.75,
        0.75,
        1,
        1,
        1,
    ]
    log = make_schedule(ScheduleConfig(name="log"), total_steps=T)
    assert log(T) == pytest.approx(0.777, abs=1e-3)


def test_alpha_max_and_horizon():
    s = make_schedule(ScheduleConfig(name="linear", alpha_max=0.5, horizon=100), total_steps=T)
    assert s(50) == pytest.approx(0.25) and s(1000) == pytest.approx(0.5)


def test_static():
    s = make_schedule(StaticConfig(alpha=0.3), total_steps=T)
    assert s(0) == s(10**9) == pytest.approx(0.3)


def test_every_registered_schedule_is_tested():
    assert set(SCHEDULES.names()) == set(EXPECTED) | {"static", "adaptive"}


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_alpha_outside_unit_interval_is_refused(bad):
    with pytest.raises(ConfigError, match=r"alpha must be in \[0, 1\]"):
        make_schedule(StaticConfig(alpha=bad), total_steps=T)
    with pytest.raises(ConfigError, match=r"alpha_max must be in \[0, 1\]"):
        make_schedule(ScheduleConfig(name="linear", alpha_max=bad), total_steps=T)


def test_unknown_schedule_lists_valid_names():
    with pytest.raises(
        UnknownNameError, match="registered: adaptive, exp, linear, log, sigmoid, static, step"
    ):
        make_schedule(ScheduleConfig(name="cosine"), total_steps=T)


def test_schedule_figure_draws_every_schedule(tmp_path):
    import matplotlib.image as mpimg

    from smarl.schedule_plot import plot_schedules

    path = tmp_path / "schedules.png"
    assert plot_schedules(str(path)) == [n for n in SCHEDULES.names() if n != "adaptive"]
    image = mpimg.imread(path)
    assert image.shape[0] > 100 and image.shape[1] > 100


def test_adaptive_alpha_follows_the_leaders_return_window_by_window() -> None:
    """Windows of 2: the first sets the baseline; a better window raises alpha, a worse one
    lowers it, an equal one holds it; alpha stays in [0, 1] and is scaled by alpha_max."""
    schedule = make_schedule(
        AdaptiveConfig(window=2, alpha_start=0.1, raise_by=0.5, lower_by=0.25, alpha_max=0.8),
        total_steps=100,
    )
    values = []
    windows = ([1.0, 3.0], [0.0, 0.0], [4.0, 4.0], [0.0, 2.0], [1.0, 1.0], [5.0, 5.0], [6.0, 6.0])
    for window in windows:
        schedule.observe(torch.tensor(window[:1]))
        schedule.observe(torch.tensor(window[1:]))  # a window may fill across calls
        values.append(schedule(0))
    # baseline 2; 0 < 2 (0.1 - 0.25, clamped); 4 > 0; 1 < 4; 1 = 1; 5 > 1; 6 > 5 (clamped)
    expected = [0.1, 0.0, 0.5, 0.25, 0.25, 0.75, 1.0]
    assert values == pytest.approx([0.8 * a for a in expected])


def test_adaptive_alpha_resumes_from_its_state() -> None:
    """Saved after alpha has moved off alpha_start and with a window half full: the resumed
    schedule takes the next step from there (0.05 -> 0.10), as the uninterrupted one does."""
    first = make_schedule(AdaptiveConfig(window=3), total_steps=10)
    first.observe(torch.tensor([1.0, 2.0, 3.0, 5.0, 6.0, 7.0, 8.0]))  # 2 windows, 1 pending
    assert first(0) == pytest.approx(0.05)
    second = make_schedule(AdaptiveConfig(window=3), total_steps=10)
    second.load_state_dict(first.state_dict())
    for schedule in (first, second):
        schedule.observe(torch.tensor([9.0, 9.0]))  # mean 8.67 > 6: raised
    assert first(0) == second(0) == pytest.approx(0.10)


@pytest.mark.parametrize(
    ("key", "value"), [("window", 0), ("raise_by", 1.5), ("lower_by", -0.1), ("alpha_start", 2.0)]
)
def test_adaptive_settings_are_checked(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=f"schedule.{key}"):
        make_schedule(AdaptiveConfig(**{key: value}), total_steps=10)
