"""Issue 33 probe: do gradient-boosted trees resolve the choices' gains better than the heads?

The gains jump at crash boundaries (a gap, a closing speed crossing a threshold), and on
tabular inputs trees are known to fit such irregular functions where MLPs prefer smooth ones
(Grinsztajn et al. 2022). One LightGBM regressor per choice on the raw observation, the gains
clipped to +-250, fitted on every DAgger round but the last and scored on the last round's
states (held-out regret per decision, as `fit_limits.py`); the entity heads' 3-fit means for
comparison are in `reference_targets_step2.txt` (leader 4.12, follower 4.73 at step 2).

    PYTHONPATH=<lightgbm> python scripts/trials/gbdt_heads.py /work/hw/easy_maddpg_s0/entities_h16 2
"""

import sys
import time

import lightgbm
import numpy as np
import torch
from target_transform import load_step, scores

SETTINGS = {  # name: LightGBM parameters
    "500 trees, 63 leaves": dict(n_estimators=500, learning_rate=0.05, num_leaves=63),
    "2000 trees, 31 leaves": dict(n_estimators=2000, learning_rate=0.02, num_leaves=31),
}


def main(folder: str, step: str) -> None:
    data, counts, margin = load_step(folder, step)
    n, n_train = counts[-1], counts[-2]
    for k, role in enumerate(["leader", "follower"][: len(data["obs"])]):
        obs, gains = data["obs"][k].numpy(), data["gains"][k]
        target = gains.clamp(-250, 250).numpy()
        g_val = gains[n_train:n]
        base = scores(torch.zeros_like(g_val), g_val, margin)[0]
        print(f"{role}, step {step}: base held-out {base:.2f}", flush=True)
        for name, params in SETTINGS.items():
            t = time.time()
            pred = np.zeros((n - n_train, gains.shape[1]), dtype=np.float32)
            own = np.zeros((n_train, gains.shape[1]), dtype=np.float32)
            for c in range(gains.shape[1] - 1):  # the base's column is 0 by definition
                model = lightgbm.LGBMRegressor(**params, n_jobs=1, verbose=-1, random_state=0)
                model.fit(obs[:n_train], target[:n_train, c])
                pred[:, c] = model.predict(obs[n_train:n])
                own[:, c] = model.predict(obs[:n_train])
            held = scores(torch.from_numpy(pred), g_val, margin)[0]
            fit = scores(torch.from_numpy(own), gains[:n_train], margin)[0]
            print(
                f"  {name}: in-sample {fit:.2f} held-out {held:.2f} ({time.time() - t:.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
