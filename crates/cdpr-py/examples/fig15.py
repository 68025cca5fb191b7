"""Redraws the paper's Fig. 15 (|tau0| over the last gait cycle, PD-type against AAN) from
`simulate`, with matplotlib: `python fig15.py fig15.png`."""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import cdpr_aan as c

# sim2 and sim3 both start from sim1's final weights ("scenario:sim1")
aan, pd = c.simulate("sim2"), c.simulate("sim3")
fig, ax = plt.subplots(figsize=(7, 3.5))
for run, label in [(aan, "AAN (10), sim2"), (pd, "PD-type (23), sim3")]:
    ts = run.timeseries
    last = ts["cycle"] == ts["cycle"].max()
    t = ts["t"][last] - ts["t"][last][0]
    tau0 = np.linalg.norm(np.column_stack([ts["tau0_x"], ts["tau0_y"], ts["tau0_phi"]])[last], axis=1)
    ax.plot(t, tau0, label=label)
ax.set_xlabel("time in cycle (s)")
ax.set_ylabel("|tau0| (N, N m mixed)")
ax.set_title("Fig. 15: robot effort, last cycle")
ax.legend()
fig.tight_layout()
fig.savefig(sys.argv[1] if len(sys.argv) > 1 else "fig15.png", dpi=120)
ratio = pd.summary["cycles"][-1]["effort_integral"] / aan.summary["cycles"][-1]["effort_integral"]
print(f"PD-type over AAN effort, last cycle: {ratio:.2f} (the paper: about 3.3)")
