"""``bert-crawl collect`` and behavioural cloning: a small Minari dataset loads, replays
exactly, names its env kwargs; bad arguments fail; interruptions leave no dataset."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import minari
import numpy as np
import pytest

from policies import cli, saved
from policies.learning import bc, collect

DATASET = "bert/crawl-smoke/expert-v0"
EPISODES = 3
TIME_LIMIT = 2.0  # s per episode: 100 control steps at 50 Hz


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """A Minari root of its own with one collected dataset (2 workers)."""
    path = tmp_path_factory.mktemp("minari")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    code = cli.main(
        [
            "collect",
            "--suite",
            "smoke",
            "--episodes",
            str(EPISODES),
            "--dataset-id",
            DATASET,
            "--workers",
            "2",
            "--time-limit",
            str(TIME_LIMIT),
            "--no-progress",
        ]
    )
    assert code == 0
    yield path
    if old is None:
        del os.environ["MINARI_DATASETS_PATH"]
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


def test_dataset_loads_with_declared_size(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    assert dataset.total_episodes == EPISODES
    episodes = list(dataset.iterate_episodes())
    assert dataset.total_steps == sum(len(ep) for ep in episodes) == EPISODES * 100
    for ep in episodes:
        assert ep.observations.shape == (len(ep) + 1, 38)
        assert ep.actions.shape == (len(ep), 8)
        assert ep.infos["stability_margin"].shape == (len(ep) + 1,)
        assert set(np.unique(ep.infos["support_feet"])) <= {0, 1, 2, 3, 4}
        for key, values in ep.infos.items():  # a dataset never holds an infinity or a NaN
            if np.asarray(values).dtype.kind == "f":
                assert np.all(np.isfinite(values)), key
        assert ep.truncations[-1] and not ep.terminations.any()
    assert sorted(p.name for p in root.iterdir()) == ["bert"]  # no temporary leftovers


def test_replay_in_recovered_env_reproduces_observations(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    env = dataset.recover_environment()
    meta = list(dataset.storage.get_episode_metadata(dataset.episode_indices))
    for ep, m in zip(dataset.iterate_episodes(), meta, strict=True):
        obs, _ = env.reset(seed=int(m["seed"]), options=m["options"])
        np.testing.assert_array_equal(obs, ep.observations[0])
        for t, action in enumerate(ep.actions):
            obs, reward, *_ = env.step(action)
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
            assert reward == ep.rewards[t]


def test_metadata_names_env_kwargs_and_seeds(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    meta = dataset.storage.metadata
    kwargs = {"terrain_suite": "smoke", "resample_terrain_seed": True, "time_limit": TIME_LIMIT}
    assert meta["bert_gym"]["env_kwargs"] == kwargs
    assert meta["bert_gym"]["seeds"] == list(range(EPISODES))
    assert dataset.env_spec.kwargs == kwargs
    assert [t["name"] for t in meta["bert_gym"]["terrains"]] == [
        "smoke_flat",
        "smoke_tiles",
        "smoke_flat",
    ]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--episodes", "0"], "episodes must be"),
        (["--suite", "nope"], "unknown terrain suite"),
        (["--workers", "0"], "workers must be"),
        (["--dataset-id", DATASET], "already exists"),
        (["--dataset-id", "no version"], "bad dataset id"),
    ],
)
def test_bad_arguments_fail_with_one_line(root, argv, message, capsys) -> None:
    code = cli.main(["collect", "--time-limit", "1", "--no-progress", *argv])
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_collection_leaves_no_dataset(tmp_path: Path, sig, monkeypatch) -> None:
    minari_root = tmp_path / "root"
    env = dict(os.environ, MINARI_DATASETS_PATH=str(minari_root))
    log = tmp_path / "stderr.txt"
    with log.open("w") as stderr:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "policies.cli",
                "collect",
                "--suite",
                "smoke",
                "--episodes",
                "400",  # minutes of walking: still running when the signal comes
                "--time-limit",
                "10",
                "--dataset-id",
                "bert/crawl-smoke/cut-v0",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )
        deadline = time.monotonic() + 120
        while "collect:" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.2)  # wait until the episodes are running (progress bar shown)
        time.sleep(1.0)
        proc.send_signal(sig)
        proc.wait(timeout=60)
    err = log.read_text()
    assert proc.returncode != 0
    if sig == signal.SIGINT:
        assert "Traceback" not in err and "no dataset written" in err
    assert not (minari_root / "bert" / "crawl-smoke" / "cut-v0").exists()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(minari_root))
    with pytest.raises(FileNotFoundError):
        minari.load_dataset("bert/crawl-smoke/cut-v0")


def test_failure_while_writing_leaves_no_dataset(tmp_path, monkeypatch) -> None:
    """Interrupted after the data were written but before the rename: nothing appears."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "root"))
    episode = collect.collect_episode(({"terrain_suite": "smoke", "time_limit": 0.2}, 0, 0))
    real = minari.create_dataset_from_buffers

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(minari, "create_dataset_from_buffers", interrupted)
    with pytest.raises(KeyboardInterrupt):
        collect.write_dataset("bert/crawl-smoke/half-v0", [episode], "smoke", 0.2)
    assert not (tmp_path / "root" / "bert" / "crawl-smoke" / "half-v0").exists()
    assert [p.name for p in tmp_path.iterdir()] == ["root"]  # the temporary root is gone


def test_behavioural_cloning_fits_saves_and_loads(root: Path, tmp_path: Path) -> None:
    model = bc.train_bc(DATASET, epochs=3, net_arch=[32])
    assert model.bc_losses[-1] < model.bc_losses[0]
    path = bc.save_bc(model, tmp_path / "bc" / "model")
    loaded, sidecar = saved.load_model(path)
    assert sidecar == {
        "algo": "ppo",
        "env_id": "BertCrawl-v0",
        "env_kwargs": {"time_limit": TIME_LIMIT},
    }
    obs, actions, _ = bc.load_demonstrations(DATASET)
    predicted, _ = loaded.predict(obs[:10], deterministic=True)
    assert predicted.shape == actions[:10].shape


def _collect_cli(*extra: str) -> int:
    return cli.main(
        ["collect", "--suite", "smoke", "--episodes", "1", "--time-limit", "0.2", "--no-progress"]
        + list(extra)
    )


def test_relative_out_root_writes_a_loadable_dataset(tmp_path, monkeypatch) -> None:
    """Issue 14 F1: Minari joined a relative root twice; the collected work was lost."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("MINARI_DATASETS_PATH", raising=False)
    assert _collect_cli("--out", "rel_root", "--dataset-id", "bert/rel-v0") == 0
    monkeypatch.setenv("MINARI_DATASETS_PATH", "rel_root")
    assert minari.load_dataset("bert/rel-v0").total_steps == 10
    assert sorted(p.name for p in (tmp_path / "rel_root").iterdir()) == ["bert"]


def test_relative_minari_datasets_path_writes_a_loadable_dataset(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", "rel2")
    assert _collect_cli("--dataset-id", "bert/rel-v0") == 0
    assert minari.load_dataset("bert/rel-v0").total_steps == 10
    assert os.environ["MINARI_DATASETS_PATH"] == "rel2"  # the user's setting is restored


_KILLED_WRITE = """
import os, sys
from policies.learning import collect
episode = collect.collect_episode(({"terrain_suite": "smoke", "time_limit": 0.2}, 0, 0))
os.rename = lambda *a: os._exit(9)  # SIGKILL-like death between the write and the rename
collect.write_dataset("bert/killed-v0", [episode], "smoke", 0.2)
"""


def test_leftover_of_a_killed_write_is_removed_by_the_next_collect(tmp_path, monkeypatch) -> None:
    """A process killed during the final write leaves its hidden temporary root inside the
    Minari root (invisible to Minari); the next collect removes it, a live one's stays."""
    root = tmp_path / "root"
    env = dict(os.environ, MINARI_DATASETS_PATH=str(root))
    proc = subprocess.run([sys.executable, "-c", _KILLED_WRITE], env=env, timeout=120)
    assert proc.returncode == 9
    leftovers = [p for p in root.iterdir() if p.name.startswith(collect.TMP_PREFIX)]
    assert len(leftovers) == 1 and (leftovers[0] / "bert" / "killed-v0").is_dir()
    assert [p.name for p in tmp_path.iterdir()] == ["root"]  # nothing beside the root
    live = root / f"{collect.TMP_PREFIX}{os.getpid()}-feed"
    live.mkdir()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    assert minari.list_local_datasets() == {}  # the half-written one is not a dataset
    assert _collect_cli("--dataset-id", "bert/next-v0") == 0
    assert sorted(p.name for p in root.iterdir()) == sorted(["bert", live.name])


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--seed", "-1"], "--seed"),
        (["--episodes", "-3"], "--episodes"),
        (["--time-limit", "nan"], "--time-limit"),
        (["--time-limit", "inf"], "--time-limit"),
    ],
)
def test_bad_numbers_name_the_option(tmp_path, argv, option, capsys) -> None:
    code = _collect_cli("--out", str(tmp_path), "--dataset-id", "bert/bad-v0", *argv)
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE
    assert option in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
