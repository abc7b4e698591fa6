"""``bert-crawl collect`` and behavioural cloning: a small Minari dataset of full crossings
loads, replays exactly, names its env kwargs and tier; the medium tier's noise is what it says;
bad arguments fail; interruptions leave no dataset."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import minari
import numpy as np
import pytest

import terrains
from policies import cli, saved
from policies.crawl.policy import CrawlPolicy
from policies.evaluation.courses import crossing_goal
from policies.learning import bc, collect
from policies.learning.collect_env import NOISE_STREAM, EpisodeJob

DATASET = "bert/crawl-smoke/expert-v0"  # the default id of the expert tier on the smoke suite
MEDIUM = "bert/crawl-smoke/medium-v0"
EPISODES = 2  # full crossings of the smoke courses: about 3 s of wall each
TIME_LIMIT = 420.0  # s, the default
MEDIUM_TIME_LIMIT = 4.0  # s: 200 steps of noisy actions, 1600 noise samples
NOISE = 0.03  # rad, the medium tier's default


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """A Minari root of its own with the expert tier (2 crossings) and a short medium one."""
    path = tmp_path_factory.mktemp("minari")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    common = ["collect", "--suite", "smoke", "--no-progress"]
    assert cli.main([*common, "--episodes", str(EPISODES), "--workers", "2"]) == 0
    medium = ["--tier", "medium", "--episodes", "1", "--time-limit", str(MEDIUM_TIME_LIMIT)]
    assert cli.main([*common, *medium]) == 0
    yield path
    if old is None:
        del os.environ["MINARI_DATASETS_PATH"]
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


def test_dataset_loads_with_declared_size(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    assert dataset.total_episodes == EPISODES
    episodes = list(dataset.iterate_episodes())
    assert dataset.total_steps == sum(len(ep) for ep in episodes) > EPISODES * 1000
    for ep in episodes:
        assert ep.observations.shape == (len(ep) + 1, 38)
        assert ep.actions.shape == (len(ep), 8)
        for key in ("stability_margin", "expert_phase", "planned_speed", "planned_margin"):
            assert ep.infos[key].shape == (len(ep) + 1,), key
        assert ep.infos["expert_phase"].dtype.kind == "i"
        assert set(np.unique(ep.infos["support_feet"])) <= {0, 1, 2, 3, 4}
        for key, values in ep.infos.items():  # a dataset never holds an infinity or a NaN
            if np.asarray(values).dtype.kind == "f":
                assert np.all(np.isfinite(values)), key
        assert ep.terminations[-1] and not ep.terminations[:-1].any()  # ends on the crossing
        assert not ep.truncations.any() and ep.infos["is_success"][-1]
        assert not ep.infos["is_success"][:-1].any()
    assert sorted(p.name for p in root.iterdir()) == ["bert"]  # no temporary leftovers


def _episode_meta(dataset) -> list[dict]:
    return list(dataset.storage.get_episode_metadata(dataset.episode_indices))


def test_every_expert_episode_is_a_full_crossing(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    entries = terrains.suite("smoke")
    meta = dataset.storage.metadata["bert_gym"]
    assert meta["tier"] == "expert" and meta["action_noise"] == 0.0 and meta["only_crossed"]
    assert meta["crossed"] == [True] * EPISODES and meta["crossed_runs"] == meta["runs"]
    for ep, m in zip(dataset.iterate_episodes(), _episode_meta(dataset), strict=True):
        goal = crossing_goal(entries[int(m["options"]["terrain_index"])])
        assert m["crossed"] and m["status"] == "success" and m["goal"] == goal
        assert ep.infos["distance"][-1] >= goal > ep.infos["distance"][-2]  # ends there
        assert m["distance"] == ep.infos["distance"][-1]
        assert json.loads(m["terrain"]) == meta["terrains"][ep.id]


def test_infos_hold_the_phase_of_each_action(root: Path) -> None:
    """``expert_phase[t + 1]`` and ``expert_leg[t + 1]`` are the expert's phase and selected leg
    for ``actions[t]`` (-1 at the reset); the expert replayed on the stored observations gives
    the stored actions, those phases and those legs."""
    ep = minari.load_dataset(DATASET)[0]
    phases, speeds = ep.infos["expert_phase"], ep.infos["planned_speed"]
    legs = ep.infos["expert_leg"]
    assert phases[0] == -1 and legs[0] == -1 and speeds[0] == 0.0
    assert set(np.unique(legs[1:])) == {0, 1, 2, 3}
    assert set(np.unique(phases[1:])) <= set(range(9)) and len(np.unique(phases[1:])) >= 5
    assert np.all(np.isfinite(ep.infos["planned_margin"])) and speeds.max() > 0
    policy, state = CrawlPolicy(), None
    for t, obs in enumerate(ep.observations[:-1]):
        action, state = policy.predict(obs, state=state, deterministic=True)
        np.testing.assert_array_equal(action, ep.actions[t])
        assert policy.telemetry[0].phase == phases[t + 1]
        assert policy.telemetry[0].selected_leg == legs[t + 1]


def test_medium_tier_stores_the_noisy_actions(root: Path) -> None:
    """The stored actions are the expert's plus N(0, 0.03^2) rad drawn from the episode's seed;
    the recovered env replays them."""
    dataset = minari.load_dataset(MEDIUM)
    meta = dataset.storage.metadata["bert_gym"]
    assert meta["tier"] == "medium" and meta["action_noise"] == NOISE
    assert not meta["only_crossed"]
    (m,) = _episode_meta(dataset)
    ep = dataset[0]
    assert len(ep) == round(MEDIUM_TIME_LIMIT / 0.02) and m["action_noise"] == NOISE
    assert ep.infos["expert_phase"].shape == ep.infos["stability_margin"].shape == (len(ep) + 1,)
    policy, state, expert = CrawlPolicy(), None, []
    for obs in ep.observations[:-1]:
        action, state = policy.predict(obs, state=state, deterministic=True)
        expert.append(action)
    noise = ep.actions - np.array(expert)
    np.testing.assert_array_equal(ep.infos["expert_action"][1:], np.array(expert))
    assert not ep.infos["expert_action"][0].any()
    assert abs(noise.std() / NOISE - 1) < 0.1 and abs(noise.mean()) < 0.1 * NOISE
    env = dataset.recover_environment()
    drawn = np.random.default_rng([int(m["seed"]), NOISE_STREAM]).normal(0, NOISE, noise.shape)
    low, high = env.action_space.low, env.action_space.high  # the expert may command a limit
    expected = np.clip(np.array(expert) + drawn, low, high).astype(np.float32)
    np.testing.assert_allclose(ep.actions, expected, atol=1e-6)  # seeded per episode
    obs, _ = env.reset(seed=int(m["seed"]), options=m["options"])
    for action in ep.actions:
        obs, *_ = env.step(action)
    np.testing.assert_array_equal(obs, ep.observations[-1])


def test_replay_in_recovered_env_reproduces_observations(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    env = dataset.recover_environment()
    for ep, m in zip(dataset.iterate_episodes(), _episode_meta(dataset), strict=True):
        obs, _ = env.reset(seed=int(m["seed"]), options=m["options"])
        np.testing.assert_array_equal(obs, ep.observations[0])
        for t, action in enumerate(ep.actions):
            obs, reward, terminated, truncated, _ = env.step(action)
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
            assert reward == ep.rewards[t]
            assert (terminated, truncated) == (ep.terminations[t], ep.truncations[t])
    assert env.spec.max_episode_steps == round(TIME_LIMIT * 50)  # what d3rlpy's get_minari reads


def test_metadata_names_env_kwargs_and_seeds(root: Path) -> None:
    dataset = minari.load_dataset(DATASET)
    meta = dataset.storage.metadata
    kwargs = {
        "terrain_suite": "smoke",
        "resample_terrain_seed": True,
        "time_limit": TIME_LIMIT,
        "terminate_on_success": True,
    }
    assert meta["bert_gym"]["env_kwargs"] == kwargs
    assert meta["bert_gym"]["seeds"] == list(range(EPISODES))
    assert dataset.env_spec.kwargs == kwargs
    assert [t["name"] for t in meta["bert_gym"]["terrains"]] == ["smoke_flat", "smoke_tiles"]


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
    code = cli.main(["collect", "--time-limit", "1", "--no-progress", "--no-only-crossed", *argv])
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
            # a shell's background job (a CI run with `&`) ignores SIGINT and the child would
            # inherit that: give it the default disposition, as a terminal's Ctrl-C finds it
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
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
    episode = collect.collect_episode(EpisodeJob("smoke", 0.2, 0, 0))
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
    """One 10-step episode (no crossing), kept."""
    return cli.main(
        ["collect", "--suite", "smoke", "--episodes", "1", "--time-limit", "0.2", "--no-progress"]
        + ["--no-only-crossed", *extra]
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
episode = collect.collect_episode(collect.EpisodeJob("smoke", 0.2, 0, 0))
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
        (["--episodes", "100000000"], "--episodes must be"),  # it hung building the jobs
        (["--time-limit", "nan"], "--time-limit"),
        (["--time-limit", "inf"], "--time-limit"),
        (["--tier", "hard"], "--tier must be one of expert, medium"),
        (["--tier", "medium", "--action-noise", "-0.1"], "--action-noise"),
        (["--tier", "medium", "--action-noise", "nan"], "--action-noise"),
        (["--tier", "medium", "--action-noise", "0"], "--action-noise"),
        (["--action-noise", "0.05"], "--action-noise is for --tier medium"),
    ],
)
def test_bad_numbers_name_the_option(tmp_path, argv, option, capsys) -> None:
    code = _collect_cli("--out", str(tmp_path), "--dataset-id", "bert/bad-v0", *argv)
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE
    assert option in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_no_crossing_within_the_tries_writes_nothing(tmp_path, capsys) -> None:
    """--only-crossed (the expert tier's default) on 10-step episodes: 3 tries, no crossing,
    one clear line, exit 1, no dataset."""
    code = cli.main(
        ["collect", "--suite", "smoke", "--episodes", "1", "--time-limit", "0.2"]
        + ["--no-progress", "--out", str(tmp_path)]
    )
    out, err = capsys.readouterr()
    assert code == 1 and "crossed 0 of 3 episodes run" in out
    assert err.strip() == (
        "bert-crawl collect: only 0 of 1 episodes crossed within 3 tries each "
        "(none on: smoke_flat); no dataset written"
    )
    assert list(tmp_path.iterdir()) == []


def test_suite_file_gives_its_name_and_replays(tmp_path, monkeypatch) -> None:
    """A JSON suite file, as evaluate takes: id from its stem, specs in the env kwargs."""
    suite = tmp_path / "my courses.json"
    suite.write_text(json.dumps([{"kind": "flat", "length": 0.1, "name": "short"}]))
    assert _collect_cli("--suite", str(suite), "--out", str(tmp_path / "root")) == 0
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "root"))
    dataset = minari.load_dataset("bert/crawl-my_courses/expert-v0")
    assert dataset.env_spec.kwargs["terrain_specs"][0]["name"] == "short"
    assert dataset.storage.metadata["bert_gym"]["suite"] == str(suite)
    (m,) = _episode_meta(dataset)
    env = dataset.recover_environment()
    obs, info = env.reset(seed=int(m["seed"]), options=m["options"])
    assert info["terrain"] == json.loads(m["terrain"])
    for action in dataset[0].actions:
        obs, *_ = env.step(action)
    np.testing.assert_array_equal(obs, dataset[0].observations[-1])


def test_only_crossed_retries_a_slot_on_further_seeds(tmp_path, monkeypatch, capsys) -> None:
    """Slot 0 crosses at its second try (seed 0 + 0 + 1 x 2), slot 1 never: the dataset holds
    the one crossing, the message names the course left out, exit status 1."""
    real = collect.collect_episode

    def fake(job):  # 10-step episodes, "crossed" as scripted
        return {**real(job), "crossed": job.slot == 0 and job.attempt == 1}

    monkeypatch.setattr(collect, "collect_episode", fake)
    code = cli.main(
        ["collect", "--suite", "smoke", "--episodes", "2", "--time-limit", "0.2"]
        + ["--no-progress", "--out", str(tmp_path)]
    )
    out, err = capsys.readouterr()
    assert code == 1 and "crossed 1 of 5 episodes run; kept 1" in out
    assert "only 1 of 2 episodes crossed" in err and "(none on: smoke_tiles); wrote the 1" in err
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset(DATASET)
    (m,) = _episode_meta(dataset)
    assert m["seed"] == 2 and m["attempt"] == 1 and m["options"]["terrain_index"] == 0
    meta = dataset.storage.metadata["bert_gym"]
    assert meta["seeds"] == [2] and meta["runs"] == 5 and meta["crossed_runs"] == 1


# --- issue 24, items 4 and 10: the root checked before the work, a race's loser keeps its data
def test_an_unusable_root_is_one_line_before_any_episode(tmp_path, capsys, monkeypatch) -> None:
    (tmp_path / "file").write_text("")
    ran = []
    monkeypatch.setattr(collect, "run_jobs", lambda *a: ran.append(a))
    argv = ["collect", "--suite", "smoke", "--episodes", "1", "--no-progress"]
    assert cli.main([*argv, "--out", str(tmp_path / "file" / "root")]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert "Minari root" in err and len(err.strip().splitlines()) == 1 and not ran


def test_the_loser_of_a_race_for_one_id_keeps_its_episodes(tmp_path, monkeypatch) -> None:
    """Another collect writes the same id while this one writes: this one's dataset is kept."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "root"))
    episode = collect.collect_episode(EpisodeJob("smoke", 0.2, 0, 0))
    real = minari.create_dataset_from_buffers

    def the_other_collect_wins(*args, **kwargs):
        dataset = real(*args, **kwargs)
        (tmp_path / "root" / "bert" / "crawl-smoke" / "race-v0").mkdir(parents=True)
        return dataset

    monkeypatch.setattr(minari, "create_dataset_from_buffers", the_other_collect_wins)
    with pytest.raises(FileExistsError, match="kept in") as caught:
        collect.write_dataset("bert/crawl-smoke/race-v0", [episode], "smoke", 0.2)
    kept = caught.value.kept
    assert kept.parent == tmp_path / "root" and kept.name.startswith(".collect-kept-")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(kept))
    assert minari.load_dataset("bert/crawl-smoke/race-v0").total_episodes == 1


def test_a_dataset_id_without_a_version_says_so(tmp_path, capsys) -> None:
    argv = ["collect", "--suite", "smoke", "--no-progress", "--out", str(tmp_path)]
    assert cli.main([*argv, "--dataset-id", "bert/crawl-x"]) == cli.EXIT_USAGE
    assert "must end in a version, e.g. 'bert/crawl-x-v0'" in capsys.readouterr().err
