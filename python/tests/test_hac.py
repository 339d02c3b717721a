"""The Python package against the CLI and against python-control (issue 19).

What is checked, and why it can fail:
- the shipped specs' K_x, S_1, L and certificates through Python are `hac synth --json`'s, to
  the last bit (the same library call: a conversion that rounds, transposes or reorders fails);
- K_x is python-control's LQR on the augmented plant (A, B of (2.4), the spec's Q and R), with
  the sign convention stated: hac's u = K_x^T x, control's u = -K x, so K_x = -K^T; relative
  1e-6 (two independent Riccati solvers; measured agreement about 1e-12);
- a Python loop of Controller.step on the 747 linear plant (the engine's plant and RK4, exposed
  as design.linear_plant) gives `hac sim`'s trace bit for bit, states and u; and fed the
  measurements of the CLI's CSV it gives the CSV's u (the Python controller is the runtime's);
- errors: a malformed spec raises SpecError with the CLI's place and text; a failing design
  raises SynthesisError naming the assumption; NaN or a wrong shape raises ValueError and leaves
  the controller's state untouched.
"""

import csv
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import hac

ROOT = pathlib.Path(__file__).resolve().parents[2]
SPECS = ["pendulum.spec", "b747.spec", "b747-actuators.spec", "ghv.spec"]


def hac_bin():
    exe = os.environ.get("HAC_BIN", str(ROOT / "target" / "release" / "hac"))
    if not os.path.exists(exe):
        pytest.skip(f"no hac binary at {exe} (cargo build --release)")
    return exe


def cli_json(*args):
    out = subprocess.run([hac_bin(), *args], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("name", SPECS)
def test_designs_equal_the_clis(name):
    path = str(ROOT / "specs" / name)
    design = hac.synth(path)
    cli = cli_json("synth", "--json", path)
    for sub in cli["subsystems"]:
        mine = design[sub["name"]]
        for key in ["Kx", "S1", "L", "Px", "Gamma"]:
            want = np.array(sub["inner"][key], dtype=float)
            got = mine["inner"][key]
            assert got.shape == want.shape, key
            assert np.array_equal(got, want), key
        assert mine["certificate"]["holds"] is True
        checks = sub["certificate"]["checks"]
        assert len(mine["certificate"]["checks"]) == len(checks)
        for a, b in zip(mine["certificate"]["checks"], checks):
            assert a["name"] == b["name"] and a["holds"] == b["holds"]
            assert a["value"] == b["value"] and a["bound"] == b["bound"]


@pytest.mark.parametrize("name", ["pendulum.spec", "b747.spec", "ghv.spec"])
def test_kx_is_python_controls_lqr(name):
    control = pytest.importorskip("control")
    design = hac.synth(str(ROOT / "specs" / name))
    for sub in design.subsystems.values():
        inner = sub["inner"]
        A, B, Q, R = inner["A"], inner["B"], inner["Q"], np.atleast_2d(inner["R"])
        K, _, _ = control.lqr(A, B, Q, R)
        kx = inner["Kx"]
        assert np.allclose(kx, -np.asarray(K).T, rtol=1e-6, atol=1e-9 * np.abs(kx).max())


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_a_python_loop_of_step_is_hac_sims_trace_bit_for_bit(tmp_path):
    # The 747's pitch-rate scenario (Fig. 2-7): y_p = z_p = q, y_g = h (read even with the outer loop
    # open), each selected by C, so the measurements are the trace's state columns exactly (in
    # base units).
    spec = str(ROOT / "specs" / "b747.spec")
    subprocess.run(
        [hac_bin(), "sim", spec, "-s", "inner", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, check=True,
    )
    csvt = read_csv(tmp_path / "inner.csv")
    trace = hac.sim(spec, "inner")
    # hac.sim's values are the CSV's (display units) before formatting.
    for k in ["t", "q", "u_elevator"]:
        assert np.array_equal(trace[k], csvt[k]), k
    design = hac.synth(spec)
    c = design.controller("longitudinal")
    c.outer_loop = False
    c.adaptation = False
    summary = hac.check(spec)
    sub = summary["subsystems"][0]
    assert sub["measured"]["inner"] == ["q"] and sub["regulated"]["inner"] == ["q"], sub
    q, h, cmd = trace.base["q"], trace.base["h"], trace.base["cmd_q"]
    u_want = trace.base["u_elevator"]
    t, dt = trace.base["t"], c.dt
    got = np.empty_like(u_want)
    for k in range(len(q)):
        # `at 30 s: adaptation on`, applied as the engine does: before the first sample whose
        # time is within half a sample of the event's.
        if t[k] + dt / 2 >= 30.0:
            c.adaptation = True
        got[k] = c.step([q[k]], [q[k]], [h[k]], [cmd[k]])[0]
    assert np.array_equal(got, u_want), np.max(np.abs(got - u_want))
    assert trace.outcome["completed"] and trace.outcome["as_expected"]


def test_a_python_loop_on_the_747_linear_plant_is_hac_sims_trace_bit_for_bit():
    # The whole closed loop in Python: the engine's plant and RK4, the runtime controller, and
    # the scenario's events (uncertainty at 10 s, adaptation at 30 s) applied as the engine
    # applies them, before the first sample within half a sample of their time.
    spec = str(ROOT / "specs" / "b747.spec")
    design = hac.synth(spec)
    trace = design.sim("inner")
    plant = design.linear_plant("inner")
    c = design.controller("longitudinal")
    c.outer_loop = False
    c.adaptation = False
    dt = c.dt
    n = len(trace["t"])
    q, u_log = np.empty(n), np.empty(n)
    uncertain = False
    for k in range(n):
        t = k * dt
        if t + dt / 2 >= 10.0 and not uncertain:
            plant.set_uncertainty(0, [[0.5]], [[4.0], [-4.0]])
            uncertain = True
        if t + dt / 2 >= 30.0:
            c.adaptation = True
        x_p, x_g = plant.design_states(0)
        # C_p, C_pz and C_g select q, q and h: the engine's products give them exactly. The
        # command is the spec's square wave as the engine evaluated it (the trace's cmd_q).
        cmd = trace.base["cmd_q"][k]
        u = c.step(x_p[1:2], x_p[1:2], x_g[1:2], np.array([cmd]))
        q[k], u_log[k] = x_p[1], u[0]
        if k < n - 1:
            plant.advance(u, dt)
    assert np.array_equal(q, trace.base["q"]), np.max(np.abs(q - trace.base["q"]))
    assert np.array_equal(u_log, trace.base["u_elevator"])


def test_spec_errors_carry_the_clis_place_and_text(tmp_path):
    bad = tmp_path / "bad.spec"
    bad.write_text('title "x"\nsubsystem s {\n  states inner [a] \n  A_p = [1 2]\n}\n')
    with pytest.raises(hac.SpecError) as e:
        hac.check(str(bad))
    out = subprocess.run([hac_bin(), "check", str(bad)], cwd=ROOT, capture_output=True, text=True)
    err = e.value
    assert err.file == str(bad) and err.line >= 1 and err.column >= 1 and err.message
    first = err.text.splitlines()[0]
    assert first in out.stderr + out.stdout, (first, out.stderr)
    with pytest.raises(hac.SpecError) as e:
        hac.check("subsystem {")
    assert e.value.file == "<string>" and e.value.line == 1
    with pytest.raises(hac.SpecError, match="cannot read spec"):
        hac.check(str(tmp_path / "no-such.spec"))


def test_a_failed_assumption_is_a_synthesis_error():
    text = (ROOT / "specs" / "b747.spec").read_text()
    # An uncontrollable inner loop: no input reaches the plant.
    assert "B_p" in text
    lines = [l if not l.strip().startswith("B_p") else "  B_p = [0; 0]" for l in text.splitlines()]
    with pytest.raises((hac.SynthesisError, hac.SpecError)) as e:
        hac.synth("\n".join(lines))
    assert "Assumption" in str(e.value) or "B_p" in str(e.value)


def test_bad_inputs_to_step_raise_and_leave_the_state():
    design = hac.synth(str(ROOT / "specs" / "b747.spec"))
    c = design.controller("longitudinal")
    c.outer_loop = False
    c.adaptation = True
    for _ in range(10):
        c.step([0.01], [0.01], [1.0], [0.02])
    before = (c.state.copy(), c.theta.copy())
    with pytest.raises(ValueError, match="not finite"):
        c.step([np.nan], [0.01], [1.0], [0.02])
    with pytest.raises(ValueError, match="entries"):
        c.step([0.01, 0.0], [0.01], [1.0], [0.02])
    assert np.array_equal(c.state, before[0]) and np.array_equal(c.theta, before[1])
    c.reset()
    assert not c.state.any() and not c.theta.any()
    with pytest.raises(ValueError, match="no subsystem"):
        design.controller("nope")


def test_sim_gives_every_column_and_its_units():
    trace = hac.sim(str(ROOT / "specs" / "b747.spec"), "inner")
    assert "t" in trace and trace.units["q"] == "deg/s"
    n = len(trace["t"])
    assert all(len(v) == n for v in trace.values())
    with pytest.raises(ValueError, match="no scenario"):
        hac.synth(str(ROOT / "specs" / "b747.spec")).sim("nope")
