"""``smarl-schedules [out.png]``: every registered alpha schedule in one figure (thesis Fig. 4.1).

Each schedule is drawn with its default settings over ``p = t / T`` in [0, 1.2] (the part past
``p = 1`` shows what happens after the horizon).
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from smarl.config import ScheduleConfig  # noqa: E402
from smarl.registry import SCHEDULES  # noqa: E402
from smarl.schedules import make_schedule  # noqa: E402

HORIZON = 10_000


def plot_schedules(path: str, static_alpha: float = 0.5) -> list[str]:
    """Draw every registered schedule of ``t`` alone into ``path`` (feedback schedules such as
    ``adaptive`` have no curve without a run); returns the names drawn."""
    steps = list(range(0, int(1.2 * HORIZON) + 1, HORIZON // 200))
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    names = []
    for name in SCHEDULES.names():
        schema = SCHEDULES.config(name) or ScheduleConfig
        cfg = schema(name=name)
        if hasattr(cfg, "alpha"):
            cfg.alpha = static_alpha
        schedule = make_schedule(cfg, total_steps=HORIZON)
        if schedule.feedback:
            continue
        names.append(name)
        label = f"{name} (alpha={static_alpha})" if hasattr(cfg, "alpha") else name
        ax.plot([t / HORIZON for t in steps], [schedule(t) for t in steps], label=label)
    ax.axvline(1.0, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("p = t / T (training progress)")
    ax.set_ylabel("alpha")
    ax.set_title("Alpha schedules (SPEC 3.4, thesis Fig. 4.1)")
    ax.set_ylim(-0.03, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return names


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="smarl-schedules", description=__doc__.split("\n")[0])
    parser.add_argument("out", nargs="?", default="schedules.png")
    parser.add_argument("--static-alpha", type=float, default=0.5)
    args = parser.parse_args(argv)
    names = plot_schedules(args.out, args.static_alpha)
    print(f"wrote {args.out}: {', '.join(names)}")


if __name__ == "__main__":
    main()
