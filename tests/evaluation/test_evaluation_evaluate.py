"""evaluate(): one batched rollout per split, metrics.json keys, per-demo rows, throw handling."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from mimic.errors import DatasetError
from mimic.evaluation import METRIC_KEYS, evaluate, write_result
from mimic.evaluation.ballistics import landing_point
from tests.helpers.evaluation import PLANE_Z, ReplayPolicy, tiny_dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return tiny_dataset(tmp_path_factory.mktemp("eval") / "ds")


def test_perfect_policy_batched_once(dataset):
    policy = ReplayPolicy(dataset)
    res = evaluate(policy, dataset, "all")
    lengths = [len(s) for s in dataset.sequences("all")]
    assert policy.calls == [(len(lengths), max(lengths) - 1)]  # one call, padded to the longest
    m = res.metrics
    assert list(m) == list(METRIC_KEYS)
    assert m["pearson"] == pytest.approx(1.0) and m["cosine"] == pytest.approx(1.0)
    assert m["position_error"] == 0.0 and m["euclidean_global"] == 0.0
    assert m["release_error"] == 0.0 and m["release_rate"] == 1.0
    assert m["throw_error"] == 0.0 and m["throw_error_released"] == 0.0
    assert list(res.per_demo["n_steps"]) == lengths
    assert (res.per_demo["release_step_rollout"] == res.per_demo["release_step_demo"]).all()


def test_shifted_policy_and_plane_relative_to_origin(dataset):
    res = evaluate(ReplayPolicy(dataset, offset=(0.05, 0.0, 0.0)), dataset, "val")
    assert res.n_demos == 2
    assert res.metrics["position_error"] == pytest.approx(0.05)
    assert res.metrics["throw_error"] == pytest.approx(0.05)
    demo = dataset.kept("val")[0]
    row = res.per_demo.iloc[0]
    assert row["plane_z"] == pytest.approx(PLANE_Z - demo.origin[2])
    # the demo's landing point agrees with an independent extrapolation of its release state
    seq = dataset.sequence(demo.id)
    r = demo.extra["release_step"]
    expect = landing_point(seq[r, 1:4], (seq[r, 1:4] - seq[r - 1, 1:4]) * 100, row["plane_z"])
    assert [row["landing_demo_x"], row["landing_demo_y"]] == pytest.approx(expect[:2])


def test_never_releasing_policy_has_infinite_throw_error(dataset, tmp_path):
    res = evaluate(ReplayPolicy(dataset, release=False), dataset, "train")
    assert res.metrics["release_rate"] == 0.0
    assert res.metrics["throw_error"] == np.inf
    assert np.isnan(res.metrics["throw_error_released"])
    out, csv = write_result(res, tmp_path / "metrics.json")
    data = json.loads(out.read_text())
    assert list(data) == list(METRIC_KEYS)
    assert data["throw_error"] is None and data["throw_error_released"] is None
    rows = pd.read_csv(csv)
    assert len(rows) == 4 and not rows["released"].any()
    assert np.isinf(rows["throw_error"]).all()


def test_partial_release_mean_over_released(dataset):
    class HalfPolicy(ReplayPolicy):
        def rollout(self, initial, steps):
            out = super().rollout(initial, steps)
            out[0, :, 8] = 0.0  # the first demo never releases
            out[1:, 1:, 1] += 0.1
            return out

    res = evaluate(HalfPolicy(dataset), dataset, "train")
    assert res.metrics["release_rate"] == pytest.approx(0.75)
    assert res.metrics["throw_error"] == np.inf
    assert res.metrics["throw_error_released"] == pytest.approx(0.1)


def test_missing_plane_is_a_dataset_error(tmp_path):
    ds = tiny_dataset(tmp_path / "ds")
    ds.meta["config"] = {}
    with pytest.raises(DatasetError, match="plane_z"):
        evaluate(ReplayPolicy(ds), ds, "val")


class LatePolicy(ReplayPolicy):
    """Replays each demo ``delay`` steps late (it waits at the initial state first), as a policy
    whose backswing is slower than its demonstration's; ``plan`` steps in run.json."""

    delay = 10

    def __init__(self, dataset, plan: int | None) -> None:
        super().__init__(dataset)
        if plan is not None:
            self.info = {"rollout_defaults": {"steps": plan}}

    def rollout(self, initial, steps):
        out = super().rollout(initial, steps)
        late = np.concatenate([np.repeat(out[:, :1], self.delay, axis=1), out], axis=1)
        late = late[:, : steps + 1].copy()
        late[:, :, 0] = out[:, :, 0]  # the time signal still advances
        return late


def test_a_throw_after_its_demo_ends_counts_within_the_plan_horizon(dataset):
    longest = max(len(s) for s in dataset.sequences("all"))
    on_time = evaluate(ReplayPolicy(dataset), dataset, "all")
    res = evaluate(LatePolicy(dataset, plan=longest + 15), dataset, "all")
    m, rows = res.metrics, res.per_demo
    # every demo releases 8 steps before its end: 10 steps late is after it (the paper's horizon)
    assert m["release_rate"] == 0.0 and m["throw_error"] == np.inf
    # ... but within the plan horizon, where the same throw lands where the demo's does
    assert m["release_rate_plan"] == 1.0
    assert (rows["release_step_plan"] == rows["release_step_demo"] + LatePolicy.delay).all()
    assert (rows["plan_steps"] == longest + 16).all()
    assert rows["landing_rollout_robust_x"].isna().all()  # no landing within the demo's length
    want = on_time.per_demo["landing_rollout_robust_x"].to_numpy()
    assert rows["landing_plan_robust_x"].to_numpy() == pytest.approx(want, abs=1e-9)
    assert m["target_miss"] == pytest.approx(on_time.metrics["target_miss"], abs=1e-9)
    assert np.isfinite(m["target_miss"])
    assert not any("target_miss is inf" in line for line in res.infinite_reasons())


def test_without_a_recorded_plan_horizon_the_demo_length_judges_the_throw(dataset):
    res = evaluate(LatePolicy(dataset, plan=None), dataset, "all")
    assert res.metrics["release_rate_plan"] == res.metrics["release_rate"] == 0.0
    assert res.metrics["target_miss"] == np.inf
    line = next(x for x in res.infinite_reasons() if x.startswith("target_miss is inf"))
    assert "within their plan horizons" in line
