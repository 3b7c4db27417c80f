"""`mimic export DATASET --format lerobot`: the LeRobot dataset is read back three ways (its files
with pyarrow and json, Hugging Face ``datasets`` as LeRobot loads it, and ``LeRobotDataset`` where
lerobot imports) and compared value by value with the mimic dataset."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from mimic.dataset import load_dataset
from mimic.features import IDX, OUTPUTS, TARGET
from tests.conftest import REPO

STATE = [IDX[name] for name in OUTPUTS]


@pytest.fixture(scope="module")
def exported(throw_session, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "lr"
    res = CliRunner().invoke(
        app, ["export", str(throw_session), "--format", "lerobot", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "12 episodes" in res.output
    return load_dataset(throw_session), out


def _episodes(ds):
    """The kept demos in export order (train, then val) with their feature arrays."""
    demos = ds.kept("train") + ds.kept("val")
    return [(d, ds.sequence(d.id)) for d in demos]


def _jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_meta_describes_the_episodes(exported):
    ds, out = exported
    info = json.loads((out / "meta" / "info.json").read_text())
    episodes = _jsonl(out / "meta" / "episodes.jsonl")
    eps = _episodes(ds)
    assert info["codebase_version"] == "v2.1"
    assert info["fps"] == round(ds.rate_hz) == 100
    assert info["total_episodes"] == len(eps) == len(episodes)
    assert [e["length"] for e in episodes] == [len(seq) - 1 for _, seq in eps]
    assert [e["mimic_demo"] for e in episodes] == [d.id for d, _ in eps]
    assert info["total_frames"] == sum(e["length"] for e in episodes)
    n_train = len(ds.kept("train"))
    assert info["splits"]["train"] == f"0:{n_train}"
    assert info["splits"].get("val", f"{n_train}:{n_train}") == f"{n_train}:{len(eps)}"
    assert info["features"]["observation.state"]["names"][7] == "release"
    assert info["features"]["action"]["shape"] == [8]
    assert _jsonl(out / "meta" / "tasks.jsonl") == [
        {"task_index": 0, "task": episodes[0]["tasks"][0]}
    ]


def _frames(out, info, ep):
    path = out / info["data_path"].format(episode_chunk=0, episode_index=ep)
    return pq.read_table(path).to_pydict()


def test_parquet_holds_every_value(exported):
    ds, out = exported
    info = json.loads((out / "meta" / "info.json").read_text())
    index = 0
    for ep, (_, seq) in enumerate(_episodes(ds)):
        cols = _frames(out, info, ep)
        assert set(cols) == set(info["features"])
        n = len(seq) - 1
        want_state = seq[:, STATE].astype(np.float32)
        np.testing.assert_array_equal(
            np.array(cols["observation.state"], np.float32), want_state[:-1]
        )
        np.testing.assert_array_equal(np.array(cols["action"], np.float32), want_state[1:])
        np.testing.assert_array_equal(
            np.array(cols["observation.target"], np.float32), seq[:-1, TARGET].astype(np.float32)
        )
        # the timestamp is mimic's time signal t = i / rate
        np.testing.assert_allclose(cols["timestamp"], seq[:-1, IDX["t"]], atol=1e-6)
        assert cols["frame_index"] == list(range(n))
        assert cols["episode_index"] == [ep] * n
        assert cols["index"] == list(range(index, index + n))
        assert cols["task_index"] == [0] * n
        index += n


def test_stats_are_those_of_the_frames(exported):
    ds, out = exported
    info = json.loads((out / "meta" / "info.json").read_text())
    stats = json.loads((out / "meta" / "stats.json").read_text())
    per_ep = _jsonl(out / "meta" / "episodes_stats.jsonl")
    eps = range(info["total_episodes"])
    state = np.concatenate([np.array(_frames(out, info, ep)["observation.state"]) for ep in eps])
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["std"], state.std(axis=0), rtol=1e-5)
    assert stats["observation.state"]["count"] == [info["total_frames"]]
    assert stats["observation.state"]["max"][7] == 1.0  # every kept demo releases
    first = np.array(_frames(out, info, 0)["action"])
    np.testing.assert_allclose(per_ep[0]["stats"]["action"]["min"], first.min(axis=0))
    assert per_ep[0]["stats"]["index"]["count"] == [len(first)]


def test_hf_datasets_loads_it_as_lerobot_does(exported, tmp_path):
    datasets = pytest.importorskip("datasets", reason="the lerobot extra is not installed")
    ds, out = exported
    hf = datasets.load_dataset(
        "parquet", data_dir=str(out / "data"), split="train", cache_dir=str(tmp_path)
    )
    assert hf.features["observation.state"].length == 8
    eps = _episodes(ds)
    assert len(hf) == sum(len(seq) - 1 for _, seq in eps)
    table = hf.with_format("numpy")
    episode = table["episode_index"]
    for ep, (_, seq) in enumerate(eps):
        rows = np.flatnonzero(episode == ep)
        state = np.stack(table["observation.state"])[rows]
        np.testing.assert_array_equal(state, seq[:-1, STATE].astype(np.float32))


def _lerobot_dataset_class():
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError:
        pytest.skip("the lerobot extra is not installed")
    except RuntimeError as exc:  # torchvision built for CUDA next to the CPU torch
        pytest.skip(f"lerobot is installed but does not import here ({exc})")
    return LeRobotDataset


def test_lerobot_dataset_reads_every_value(exported):
    LeRobotDataset = _lerobot_dataset_class()
    ds, out = exported
    lr = LeRobotDataset("mimic/throws", root=out)
    assert lr.fps == 100
    eps = _episodes(ds)
    assert lr.num_episodes == len(eps)
    i = 0
    for ep, (_, seq) in enumerate(eps):
        for step in range(len(seq) - 1):
            item = lr[i]
            assert int(item["episode_index"]) == ep and int(item["frame_index"]) == step
            np.testing.assert_array_equal(
                item["observation.state"].numpy(), seq[step, STATE].astype(np.float32)
            )
            np.testing.assert_array_equal(
                item["action"].numpy(), seq[step + 1, STATE].astype(np.float32)
            )
            np.testing.assert_array_equal(
                item["observation.target"].numpy(), seq[step, TARGET].astype(np.float32)
            )
            i += 1


def test_refusals_are_one_line(exported, tmp_path):
    ds, out = exported
    runner = CliRunner()
    res = runner.invoke(app, ["export", str(ds.path), "--out", str(out)])
    assert res.exit_code == 1 and "already exists (use --overwrite" in res.output
    res = runner.invoke(
        app, ["export", str(ds.path), "--format", "rlds", "--out", str(tmp_path / "x")]
    )
    assert res.exit_code == 1 and "the formats are: lerobot" in res.output
    res = runner.invoke(app, ["export", str(tmp_path / "none"), "--out", str(tmp_path / "y")])
    assert res.exit_code == 1 and "no such dataset folder" in res.output
    assert not (tmp_path / "y").exists()
    res = runner.invoke(app, ["export", str(ds.path), "--out", str(out), "--overwrite"])
    assert res.exit_code == 0, res.output


def test_the_export_given_back_to_mimic_is_named(exported):
    _, out = exported
    res = CliRunner().invoke(app, ["train", str(out), "--out", str(out.parent / "run")])
    assert res.exit_code == 1
    assert (
        "this is a LeRobot dataset folder, written by `mimic export --format lerobot`"
        in " ".join(res.output.split())
    )


def test_docs_example_prints_what_it_shows(throw_session, tmp_path, monkeypatch):
    """docs/export.md's example output is what the export of the 12-demo session prints."""
    import re

    page = (REPO / "docs" / "export.md").read_text()
    block = re.search(r"## LeRobot out.*?```bash\n(.*?)```", page, re.S)
    assert block is not None
    command, shown = block.group(1).splitlines()[:2]
    assert command.startswith("mimic export dataset/ --format lerobot --out lerobot/")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["export", str(throw_session), "--out", "lerobot"])
    assert res.exit_code == 0, res.output
    assert res.output.strip() == shown.removeprefix("# ").strip()
