"""The Python package against the CLI and its promises. The CLI binary is
target/release/cdpr-aan (or $CDPR_AAN_BIN); build it first (`cargo build --release`)."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import cdpr_aan as c

ROOT = pathlib.Path(__file__).resolve().parents[3]
BIN = os.environ.get("CDPR_AAN_BIN", str(ROOT / "target" / "release" / "cdpr-aan"))


def cli(*args: str) -> str:
    return subprocess.run([BIN, *args], check=True, capture_output=True, text=True).stdout


def test_kinematics_match_the_cli_json():
    # the same Rust function behind both: equal to the last bit the JSON carries
    pose = (0.23, 0.37, 0.31)
    want = json.loads(cli("kinematics", "--pose", ",".join(map(str, pose)), "--json"))
    got = c.Robot.paper().kinematics(np.array([pose]))
    np.testing.assert_allclose(got["lengths"][0], want["lengths"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(got["jacobians"][0], want["jacobian"], rtol=0, atol=1e-15)
    assert got["closure_margin"][0] > 0 and want["wrench_closure"]


def test_kinematics_of_many_poses_has_the_documented_shapes():
    robot = c.Robot.paper()
    poses = np.column_stack([np.linspace(-0.2, 0.2, 50), np.full(50, 0.4), np.zeros(50)])
    k = robot.kinematics(poses)
    assert k["lengths"].shape == (50, 4) and k["jacobians"].shape == (50, 4, 3)
    assert k["closure_margin"].shape == (50,)
    # a non-finite pose is a NaN row, not an exception
    bad = robot.kinematics(np.array([[np.nan, 0.4, 0.0]]))
    assert np.isnan(bad["lengths"]).all()


def test_tensions_hold_the_body_and_nan_outside():
    robot = c.Robot.paper()
    weight = robot.mass * 9.81
    poses = np.array([[0.23, 0.37, 0.31], [3.0, 3.0, 0.0]])
    wrenches = np.array([[0.0, weight, 0.0], [0.0, weight, 0.0]])
    tau = robot.tensions(poses, wrenches)
    lo, hi = robot.tension_limits
    assert (tau[0] >= lo - 1e-9).all() and (tau[0] <= hi + 1e-9).all()
    # the cables' wrench -J^T tau equals the asked wrench: check with the Jacobian
    jac = robot.kinematics(poses[:1])["jacobians"][0]
    np.testing.assert_allclose(-jac.T @ tau[0], wrenches[0], atol=1e-6)
    assert np.isnan(tau[1]).all(), "far outside the frame: no admissible tensions"


def test_simulate_matches_the_cli_summary(tmp_path):
    out = tmp_path / "sim1"
    cli("simulate", "sim1", "--summary-only", "--out", str(out))
    want = json.loads((out / "summary.json").read_text())
    run = c.simulate(c.Scenario.load("sim1"), timeseries=False)
    assert run.summary == want


def test_sim2_from_sim1_weights_reproduces_the_cli(tmp_path):
    out = tmp_path / "sim2"
    cli("simulate", "sim2", "--out", str(out))
    want = json.loads((out / "summary.json").read_text())
    run = c.simulate("sim2")
    assert run.summary == want
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert list(run.timeseries) == header
    csv = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, usecols=range(len(header) - 1))
    np.testing.assert_array_equal(csv[:, header.index("e_x")], run.timeseries["e_x"])
    assert run.timeseries["supervisor"][0] == "running"
    assert run.to_pandas().shape == (csv.shape[0], len(header))
    assert run.cycles["rms_position_error_m"].shape == (5,)
    # every metric is a float array, the optional nn_share included (NaN where it does not apply)
    assert all(v.dtype.kind in "fiub" for v in run.cycles.values())
    assert run.summary["convergence"]["cycles_to_converge"] == 1


def test_simulate_many_resolves_weights_once_and_matches_one_by_one():
    s = c.Scenario.load("sim2").with_values({"faults.noise_position": 1e-3})
    seeds = [s.with_values({"faults.seed": k}) for k in (1, 2, 3)]
    many = c.simulate_many(seeds, cycles=1)
    one = [c.simulate(x, cycles=1, timeseries=False) for x in seeds]
    assert [r.summary for r in many] == [r.summary for r in one]
    assert many[0].summary != many[1].summary, "the seeds change the noise"


def test_errors_are_typed_and_one_line():
    with pytest.raises(c.FileError) as e:
        c.Scenario.load("no-such-scenario")
    assert isinstance(e.value, OSError) and "\n" not in str(e.value)
    with pytest.raises(c.ConfigError) as e:
        c.Scenario.load("sim1").with_values({"controller.kp": [1, 2, 3, 4]})
    assert isinstance(e.value, ValueError) and "expected 3 numbers" in str(e.value)
    with pytest.raises(c.ConfigError):
        c.Robot.paper().kinematics(np.zeros((3, 2)))
    with pytest.raises(c.ConfigError, match="rho"):
        c.Scenario.load("sim1").with_values({"controller.rho": 1000.0})


def test_controller_steps_and_weights_round_trip():
    ctl = c.Controller({"law": "aan"})
    pose = [0.23, 0.37, 0.31]
    desired = [pose, [0, 0, 0], [0, 0, 0]]
    tau0 = ctl.step(1e-3, [0.24, 0.37, 0.31], [0, 0, 0], desired)
    # the cables apply -tau0 (eq. (1) with tau0 = J^T tau): e_x > 0 gives tau0_x > 0,
    # a pull back towards q_d
    assert tau0.shape == (3,) and tau0[0] > 0
    w = np.full((ctl.neurons, 3), 1e200)
    ctl.weights = w
    norm = np.linalg.norm(ctl.weights)
    assert abs(norm - 150.0) < 1e-9, "projected onto |W|_F = W_max, not zeroed"
    bound = ctl.command_bound
    assert bound is not None and abs(bound[0] - 576.4) < 0.1


def test_sweep_mirrors_the_cli():
    points = c.sweep("sim2", ["subject.ability=0.5:1:2"], cycles=1)
    assert [p["values"]["subject.ability"] for p in points] == [0.5, 1.0]
    effort = [p["metrics"]["effort_integral"] for p in points]
    assert effort[0] > effort[1], "a weaker subject gets more help"


def test_columns_are_documented():
    names = [n for n, _, _ in c.timeseries_columns(4)]
    assert names[:3] == ["cycle", "t", "x"] and names[-1] == "supervisor"
