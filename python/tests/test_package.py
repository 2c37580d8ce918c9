"""The package against the command line of the same build: metrics, traces, errors."""

import json

import numpy as np
import pytest

import surgbench


def test_run_equals_run_json_to_the_last_digit(bench):
    cli = json.loads(bench("run", "paper_assisted", "--seed", 3, "--repeats", 2, "--json", "--quiet").stdout)
    py = surgbench.load("paper_assisted").run(seed=3, repeats=2)
    assert cli == [py]  # floats compared exactly: serde_json prints them round-trip
    assert py["runs"][0]["seed"] == 3 and len(py["runs"]) == 2
    assert surgbench.load("paper_assisted").run(seeds=range(3, 5)) == py


def test_overrides_are_run_set(bench):
    cli = json.loads(bench("run", "paper_assisted", "--seed", 1, "--repeats", 1, "--json", "--quiet",
                           "--set", "tracker.rate_hz=250", "--set", "controller.kind=imu_fusion").stdout)
    s = surgbench.load("paper_assisted", {"tracker.rate_hz": 250, "controller.kind": "imu_fusion"})
    py = s.run(seed=1, repeats=1)
    assert cli == [py]
    assert py["controller"] == "ImuFusion"
    # The override changed the run: the scenario as shipped gives other errors.
    plain = surgbench.load("paper_assisted").run(seed=1, repeats=1)
    assert plain["runs"][0]["errors"] != py["runs"][0]["errors"]


def test_trace_means_equal_inspect(bench, tmp_path):
    rrd = tmp_path / "r.rrd"
    bench("run", "paper_assisted", "--seed", 2, "--repeats", 1, "--quiet", "--record", rrd)
    inspected = json.loads(bench("inspect", rrd, "--json").stdout)["recomputed"]
    tr = surgbench.load("paper_assisted").trace(seed=2)
    e = tr.errors()
    assert e["samples"] == inspected["samples"]
    for k in ("depth_mm", "horizontal_mm", "combined_mm"):
        # numpy's pairwise sums against the bench's running sums: 1e-12 relative is about
        # 10⁴ times the rounding of 10⁴ samples, far below any change of the trace.
        assert e[k] == pytest.approx(inspected[k], rel=1e-12, abs=0), k
    # The trace's run is the metrics' run.
    run = surgbench.load("paper_assisted").run(seed=2, repeats=1)["runs"][0]
    assert tr.metrics == run
    assert len(tr) == len(tr.t_s) == tr.slider_mm.shape[0] and tr.burr_task_mm.shape[1] == 3
    assert np.all(np.diff(tr.t_s) > 0)
    # The tracker's frames at its 20 Hz over the 10 s run, each delivered after it was taken.
    t = tr.tracker
    assert 190 <= len(t["t_measured_s"]) <= 201
    assert np.all(t["t_delivered_s"] >= t["t_measured_s"])
    assert t["base"].shape[1] == 7


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"tracker.rate_hz": -5}, "tracker.rate_hz"),
        ({"tracker.ratez": 5}, "tracker.ratez"),
        ({"controller.kind": "telepathy"}, "controller.kind"),
        ({"physics.rate_hz": float("nan")}, "physics.rate_hz"),
    ],
)
def test_bad_overrides_raise_value_error_with_the_cli_message(bench, overrides, key):
    with pytest.raises(ValueError) as e:
        surgbench.load("paper_assisted", overrides)
    msg = str(e.value)
    assert key in msg
    (k, v), = overrides.items()
    v = "nan" if v != v else json.dumps(v) if isinstance(v, str) else v
    cli = bench("run", "paper_assisted", "--set", f"{k}={v}", "--quiet", check=False)
    assert cli.returncode == 2
    assert cli.stderr.strip() == f"error: {msg}"


def test_values_python_cannot_say_in_toml_are_named():
    with pytest.raises(ValueError, match=r'overrides\["tracker.rate_hz"\]'):
        surgbench.load("paper_assisted", {"tracker.rate_hz": object()})


def test_a_missing_scenario_names_the_file():
    with pytest.raises(ValueError, match="no_such_scenario"):
        surgbench.load("no_such_scenario.toml")


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, True])
def test_bad_seeds_raise_value_error(seed):
    s = surgbench.load("paper_assisted")
    with pytest.raises(ValueError, match="seed"):
        s.run(seed=seed, repeats=1)
