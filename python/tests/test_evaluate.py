"""`evaluate` against `hapbrake evaluate`: the same report and the same runs."""

import json
import math

import numpy as np
import pandas as pd
import pytest

import hapbrake
from conftest import cli_json, without_wall_time


def flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        elif isinstance(v, list):
            out.update(flatten({str(i): x for i, x in enumerate(v)}, name + "."))
        else:
            out[name] = v
    return out


def same(a, b):
    if b is None:
        return (isinstance(a, float) and math.isnan(a)) or a == ""
    return a == b


def test_a_small_population_equals_the_binarys(cli, tmp_path):
    runs_file = tmp_path / "runs.json"
    want = cli_json(
        cli, "evaluate", "--members", 3, "--seed", 7, "--duration", 1.5,
        "--ve-rates", "100,25", "--json", "--runs", runs_file,
    )
    done = []
    ev = hapbrake.evaluate(
        members=3, seed=7, duration=1.5, ve_rates=[100, 25],
        progress=lambda n, total: done.append((n, total)),
    )
    assert without_wall_time(ev.summary) == without_wall_time(want)
    assert list(ev.summary) == list(want)
    file = json.loads(runs_file.read_text())
    # progress counts every simulation: the 24 runs and the chaos floor's (indirect
    # against itself with ΔE_nd × (1 + 10⁻⁴), one per member and rate)
    assert len(file["chaos_runs"]) == 3 * 2
    assert done[-1] == (24 + 6, 24 + 6)
    # the table: one row per run, the verdict's fields as columns
    assert len(ev.runs["member"]) == len(file["runs"]) == 24
    for i, run in enumerate(file["runs"]):
        for k, v in flatten(run).items():
            if k == "wall_time_s":
                continue
            got = ev.runs[k][i].item()
            assert same(got, v), (i, k, got, v)
    assert len(ev.members["index"]) == 3
    for i, m in enumerate(file["members"]):
        for k, v in m.items():
            assert same(ev.members[k][i].item(), v), (i, k)
    assert ev.table.startswith("population: 3 members, seed 7;")
    assert str(ev) == ev.table


def test_the_table_is_a_dataframe():
    ev = hapbrake.evaluate(members=2, duration=0.5, ve_rates=[100], controllers=["basic", "bounded"], jobs=1)
    df = pd.DataFrame(ev.runs)
    assert df.shape[0] == 4
    assert list(df["controller"]) == ["basic", "bounded", "basic", "bounded"]
    assert df["passive"].dtype == bool and df["min_energy_n"].dtype == np.float64
    assert "gamma_bins.17.ticks" in df.columns
    joined = df.merge(pd.DataFrame(ev.members), left_on="member", right_on="index")
    assert joined.shape[0] == 4
    assert df.groupby("controller")["passive"].mean()["bounded"] == 1.0


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"members": 0}, "members 0 is invalid: allowed 1 ≤ N ≤ 100000"),
        ({"duration": -1}, "duration -1 is invalid: allowed 0 < S ≤ 600 s"),
        ({"duration": float("nan")}, "duration NaN is invalid"),
        ({"ve_rates": [30]}, "ve_rates 30 is invalid: allowed 10–100 Hz"),
        ({"ve_rates": []}, "ve_rates [] is invalid"),
        ({"controllers": ["pid"]}, "controllers: "),
        ({"controllers": []}, "controllers [] is invalid"),
    ],
)
def test_bad_requests_raise(kwargs, message):
    with pytest.raises(ValueError) as e:
        hapbrake.evaluate(**kwargs)
    assert str(e.value).startswith(message), str(e.value)


def test_bad_types_raise():
    with pytest.raises(OverflowError):
        hapbrake.evaluate(members=-1)
    with pytest.raises(TypeError):
        hapbrake.evaluate(progress=3)
    with pytest.raises(TypeError):
        hapbrake.evaluate(ve_rates="100")


def test_a_progress_callback_that_raises_cancels_the_rest():
    class Stop(Exception):
        pass

    def progress(done, total):
        if done > 0:
            raise Stop()

    with pytest.raises(Stop):
        hapbrake.evaluate(members=50, duration=2.0, progress=progress)


def test_the_device_populations_equal_the_binarys(cli, tmp_path):
    # the knob's two classes and PTER, 3 members each, two controllers, 1 s: the report
    # and every run as `hapbrake evaluate --device … --json --runs`
    for device, classes in [("rotary-1dof", {"rotary-1dof", "rotary-1dof-detents"}),
                            ("redundant-planar", {"redundant-planar"})]:
        runs_file = tmp_path / f"{device}.json"
        want = cli_json(cli, "evaluate", "--device", device, "--members", 3, "--seed", 5,
                        "--duration", 1.0, "--ve-rates", "100,20",
                        "--controllers", "basic,bounded", "--json", "--runs", runs_file)
        ev = hapbrake.evaluate_devices(device, members=3, seed=5, duration=1.0,
                                       ve_rates=[100, 20], controllers=["basic", "bounded"])
        assert ev.summary == want
        assert {r["class"] for r in ev.summary["rows"]} == classes
        runs = json.loads(runs_file.read_text())
        assert len(ev.runs["class"]) == len(runs) == 3 * len(classes) * 2 * 2
        for i, r in enumerate(runs):
            assert ev.runs["class"][i] == r["class"] and ev.runs["member"][i] == r["member"]
            for k, v in r["verdict"].items():
                assert same(ev.runs[k][i].item(), v), (device, i, k)
        assert "bounded" in str(ev)


def test_device_evaluation_bad_input():
    with pytest.raises(ValueError, match="members 0 is invalid"):
        hapbrake.evaluate_devices("all", members=0)
    with pytest.raises(ValueError, match="ve-rates 30 is invalid"):
        hapbrake.evaluate_devices("all", ve_rates=[30])
    with pytest.raises(hapbrake.ConfigError, match="no-such.toml"):
        hapbrake.evaluate_devices("no-such.toml")
