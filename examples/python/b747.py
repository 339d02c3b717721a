"""The 747's pitch-rate loop from Python, notebook style (issue 19): design it with hac, check the
baseline's loop margins against python-control, fly it with hac's controller in a Python loop of
our own, and plot it with matplotlib when it is installed.

Run from the repository root after `./hac.sh setup` (which makes .venv/python with hac in it):

    .venv/python/bin/python examples/python/b747.py [--plot out/b747-python.png]

CI runs it (without --plot) through `./hac.sh test`; it exits non-zero when a check fails.
"""

import argparse
import pathlib

import numpy as np

import hac

ROOT = pathlib.Path(__file__).resolve().parents[2]
SPEC = str(ROOT / "specs" / "b747.spec")

parser = argparse.ArgumentParser()
parser.add_argument("--plot", help="write the figure here (needs matplotlib)")
args = parser.parse_args()

# 1. Design: every matrix of design.json as a numpy array, and the certificate.
design = hac.synth(SPEC)
sub = design["longitudinal"]
inner = sub["inner"]
print(design)
print("K_x^T =", inner["Kx"].T)
failed = [c["name"] for c in sub["certificate"]["checks"] if not c["holds"]]
assert sub["certificate"]["holds"] and not failed, failed

# 2. The baseline's margins at the plant input, against python-control. hac's law is
# u = K_x^T x, so the loop broken at u is L(s) = -K_x^T (sI - A)^-1 B (negative feedback).
try:
    import control
except ImportError:
    control = None
if control is not None:
    A, B, Kx = inner["A"], inner["B"], inner["Kx"]
    loop = control.ss(A, B, -Kx.T, np.zeros((1, 1)))
    gm, pm, wcg, wcp = control.margin(loop)
    mine = sub["margins"]["state_feedback"][0]
    print(f"phase margin: hac {mine['pm_deg']:.3f} deg at {mine['crossover_rad_s']:.3f} rad/s, "
          f"python-control {pm:.3f} deg at {wcp:.3f} rad/s")
    assert abs(pm - mine["pm_deg"]) < 0.05, (pm, mine)
    assert abs(wcp - mine["crossover_rad_s"]) < 1e-3 * mine["crossover_rad_s"], (wcp, mine)
else:
    print("python-control not installed: margins not compared")

# 3. Fly it: hac's controller in our own loop, on the design model (1.6) integrated by RK4 here,
# with the thesis's uncertainty (Lambda = 0.5, Psi_p = [4; -4]) from 10 s and adaptation from
# 30 s, as the spec's scenario `inner` does (Fig. 2-7).
summary = hac.check(SPEC)
s = summary["subsystems"][0]
plant = s["plant"]
A_p, B_p = np.array(plant["A_p"], float), np.array(plant["B_p"], float)
A_g, B_gp, B_gd = (np.array(plant[k], float) for k in ("A_g", "B_gp", "B_gd"))
c = design.controller("longitudinal")
c.outer_loop = False
dt = c.dt
x_p, x_g = np.zeros(2), np.zeros(2)          # [alpha, q], [theta, h]
lam, psi = 1.0, np.zeros((2, 1))


def f(xp, xg, u):
    # (1.6): x_p' = A_p x_p + B_p (Lambda u + Psi_p^T x_p) + B_gd x_g
    du = lam * u + psi.T @ xp
    return A_p @ xp + B_p @ du + B_gd @ xg, A_g @ xg + B_gp @ xp


ts, qs, cmds, us = [], [], [], []
for k in range(int(60.0 / dt) + 1):
    t = k * dt
    if t + dt / 2 >= 10.0:
        lam, psi = 0.5, np.array([[4.0], [-4.0]])
    c.adaptation = t + dt / 2 >= 30.0
    cmd = np.deg2rad(2.0) * (1.0 if (t % 20.0) < 10.0 else -1.0)
    u = c.step([x_p[1]], [x_p[1]], [x_g[1]], [cmd])
    ts.append(t), qs.append(x_p[1]), cmds.append(cmd), us.append(u[0])
    k1 = f(x_p, x_g, u)
    k2 = f(x_p + dt / 2 * k1[0], x_g + dt / 2 * k1[1], u)
    k3 = f(x_p + dt / 2 * k2[0], x_g + dt / 2 * k2[1], u)
    k4 = f(x_p + dt * k3[0], x_g + dt * k3[1], u)
    x_p = x_p + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    x_g = x_g + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])

ts, qs, cmds = np.array(ts), np.rad2deg(qs), np.rad2deg(cmds)
late = (ts >= 40.0) & (ts < 60.0)
rms_ours = float(np.sqrt(np.mean((qs[late] - cmds[late]) ** 2)))
trace = hac.sim(SPEC, "inner")
sel = (trace["t"] >= 40.0) & (trace["t"] < 60.0)
rms_hac = float(np.sqrt(np.mean((trace["q"][sel] - trace["cmd_q"][sel]) ** 2)))
print(f"rms pitch-rate error 40-60 s: our Python loop {rms_ours:.4f} deg/s, hac sim {rms_hac:.4f}")
# Our loop integrates the same model by the same method but with numpy's arithmetic: equal to
# rounding, not to the bit (tests/test_hac.py checks the bit-for-bit case).
assert abs(rms_ours - rms_hac) < 1e-6 * max(rms_hac, 1e-12) + 1e-9, (rms_ours, rms_hac)

if args.plot:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no figure")
    else:
        fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
        ax[0].plot(trace["t"], trace["cmd_q"], "r--", label="command")
        ax[0].plot(ts, qs, label="q, Python loop")
        ax[0].set_ylabel("q [deg/s]")
        ax[0].legend()
        ax[1].plot(ts, np.rad2deg(us))
        ax[1].set_ylabel("elevator [deg]")
        ax[1].set_xlabel("t [s]")
        fig.savefig(args.plot, dpi=100)
        print("figure:", args.plot)
print("ok")
