import sys
from smarl.plot import read_scalars
for run in sys.argv[1:]:
    sc = read_scalars(f"{run}/tb")
    keys = [k for k in sc if k.startswith("eval/return")]
    for k in keys:
        c = sc[k]
        print(run.split('/')[-1], k.split('/')[-1], " ".join(f"{v:.0f}" for v in c.values))
    for k in [k for k in sc if "mean_forward_speed" in k or "crash_rate" in k]:
        print("   ", k, " ".join(f"{v:.2f}" for v in sc[k].values))
