"""benchmarks/offline_rl.py: the commands it runs for each variant (and skips when their output
exists), and the table and figure it makes from a fit's record and an evaluation folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from benchmark_loader import fake_tool, load_benchmark
from test_compare_learners import SPECS, _evaluation, _traj


@pytest.fixture(scope="module")
def orl():
    return load_benchmark("offline_rl")


def test_run_fits_each_variant_on_the_point_s_datasets(orl, tmp_path, monkeypatch) -> None:
    calls: list[list[str]] = []

    monkeypatch.setattr(orl.curve, "_tool", fake_tool(calls, tmp_path))
    args = orl.argparse.Namespace(
        point=21, steps=300, variants=["td3bc-ln", "iql"], out=str(tmp_path)
    )
    orl.run(args)
    assert [c[0] for c in calls] == ["collect"] * 4 + ["offline", "evaluate"] * 2
    fit = calls[4]
    assert fit[:4] == ["offline", "--algo", "td3bc", "--critic-layer-norm"]
    assert fit[fit.index("--steps") + 1] == "300" and fit[fit.index("--history") + 1] == "3"
    assert fit[fit.index("--dataset") + 1 :] == orl.curve.datasets_of(21, [7, 21])
    assert calls[6][:3] == ["offline", "--algo", "iql"]
    calls.clear()
    orl.run(args)  # everything exists: nothing runs again
    assert calls == []


def _record(folder: Path, q: list[float]) -> None:
    log = {"steps": [1000 * (i + 1) for i in range(len(q))], "q_mean": q}
    log["critic_loss"] = [1.0 + abs(v) for v in q]
    record = {"fit_seconds": 12.4, "samples": 100, "log": log, "datasets": [], "settings": {}}
    record["settings"]["gamma"] = 0.99
    (folder / "offline.json").write_text(json.dumps(record))


def test_table_and_figure_from_the_records(orl, tmp_path) -> None:
    from policies.evaluation.courses import goals

    g_step, _ = goals(SPECS, None)
    crossed = [_traj(g_step + 0.001, 100.0, [0.03, 0.019]), _traj(0.01, 420.0, [])]
    _evaluation(tmp_path / "td3bc" / "eval", "td3bc.zip", crossed)
    _record(tmp_path / "td3bc", [1.0, 50.0, 9727.4])
    standing = [_traj(-0.01, 420.0, []), _traj(-0.01, 420.0, [])]
    _evaluation(tmp_path / "iql" / "eval", "iql.zip", standing)
    _record(tmp_path / "iql", [1.0, 20.0, 58.9])
    rows = orl.summarise(tmp_path, ["td3bc", "td3bc-ln", "iql"])
    assert list(rows) == ["td3bc", "iql"]  # td3bc-ln has no evaluation
    assert (rows["td3bc"]["crossed"], rows["td3bc"]["clean"], rows["td3bc"]["low"]) == (1, 0, 1)
    assert rows["iql"]["liftoffs"] == 0 and rows["iql"]["sm_min"] is None
    assert orl.main(["--out", str(tmp_path), "--from-records"]) == 0
    table = (tmp_path / "offline_rl.md").read_text()
    assert "| td3bc | 1/2 | 0 | 0 | 1.90 | 1 / 2 |" in table and "| 12 | 9727 |" in table
    assert "| iql | 0/2 | 0 | 0 | - | 0 / 0 |" in table
    rows["iql"]["complete"] = False
    assert "| iql (incomplete) | 0/2 |" in orl.markdown(rows)
    assert (tmp_path / "offline_rl.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_options_name_themselves(orl, tmp_path, capsys) -> None:
    for argv, name in ((["--point", "0"], "--point"), (["--steps", "0"], "--steps")):
        with pytest.raises(SystemExit):
            orl.main([*argv, "--out", str(tmp_path)])
        assert name in capsys.readouterr().err
    assert orl.main(["--out", str(tmp_path), "--from-records"]) == 1  # nothing evaluated


def test_data_return_is_the_discounted_return_to_the_episode_end(orl, tmp_path, monkeypatch):
    import minari
    import numpy as np

    from policies import cli

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ident = "bert/offline-return/expert-v0"
    argv = ["collect", "--suite", "smoke", "--episodes", "1", "--time-limit", "0.2"]
    assert cli.main(argv + ["--no-progress", "--no-only-crossed", "--dataset-id", ident]) == 0
    (ep,) = minari.load_dataset(ident).iterate_episodes()
    r = np.asarray(ep.rewards, dtype=float)
    assert orl.data_return([ident], 0.0) == pytest.approx(r.mean())
    by_hand = [sum(0.5**k * v for k, v in enumerate(r[t:])) for t in range(len(r))]
    assert orl.data_return([ident], 0.5) == pytest.approx(np.mean(by_hand))
