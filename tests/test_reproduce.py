"""experiments.reproduce: order, deadline, resume, pack, merge, reports (quickstart at smoke
size: the programs test_runs.py compiles)."""

import os
import shutil
import tarfile

import pytest

from fake_clock import FakeClock, TimedTrainer
from mjx_dex.experiments import reproduce, runner
from mjx_dex.experiments.reproduce import PRIORITY, ReproduceConfig


def test_the_plan_follows_the_priority_order_and_refuses_unknown_names(capsys):
    assert ReproduceConfig().plan == PRIORITY == ("hand_block_fast", "grasp_algos", "pirl", "needle", "marl_vs_single", "kinesthetic")
    assert ReproduceConfig(only=("quickstart", "needle", "hand_block_fast")).plan == ("hand_block_fast", "needle", "quickstart")
    assert reproduce.main(["--only", "needle,hand_block_slow"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("error: --only: unknown experiment 'hand_block_slow'")


def test_merging_a_file_that_is_not_a_pack_names_it_in_one_error_line(tmp_path, capsys):
    not_a_pack = tmp_path / "notes.txt"
    not_a_pack.write_text("not a tar file")
    for path in (not_a_pack, tmp_path / "missing.tgz"):
        assert reproduce.main(["--merge", str(path), "--out", str(tmp_path / "out")]) == 2
        error = capsys.readouterr().err.strip().splitlines()
        assert error == [f"error: --merge: {path} is not a pack (a tar.gz written by --pack)"]


def eval_mtimes(out):
    return {os.path.join(d, "eval.csv"): os.stat(os.path.join(d, "eval.csv")).st_mtime_ns
            for d, _, files in os.walk(out) if "eval.csv" in files}  # fmt: skip


@pytest.fixture(scope="module")
def stopped_then_resumed(tmp_path_factory):
    """A deadline that stops the first experiment after its first iteration (and starts no
    other), a copy of that partial directory, then the same command without a deadline.

    The deadline is on a clock the test controls (``runner.clock``, the process 0 s old):
    each training iteration takes 10 s of it and nothing else any. Of the 8 s limit the
    summary keeps 2, so quickstart gets 6 and, after its first iteration (10 s), neither
    another one fits nor does hand_block_fast start."""
    out = str(tmp_path_factory.mktemp("reproduce") / "out")
    plan = ("quickstart", "hand_block_fast")
    clock = FakeClock()
    make_trainer = runner.trainer_for
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(runner, "clock", clock)
        patch.setattr(runner, "process_age_s", lambda: 0.0)
        patch.setattr(runner, "trainer_for", lambda config: TimedTrainer(make_trainer(config), clock, 10.0))
        stopped = reproduce.reproduce(ReproduceConfig(out=out, only=plan, stop_after_s=8.0, smoke=True, priority=plan))
    partial = out + "-partial"
    shutil.copytree(out, partial)
    resumed = reproduce.reproduce(ReproduceConfig(out=out, only=("quickstart",), smoke=True))
    return out, partial, stopped, resumed


def test_a_deadline_stops_at_an_iteration_boundary_and_the_same_command_finishes(stopped_then_resumed):
    out, partial, stopped, resumed = stopped_then_resumed
    assert stopped["quickstart"]["state"] == "partial" and "hand_block_fast" not in stopped  # nothing starts after the deadline
    with open(os.path.join(partial, "quickstart", "train.csv")) as f:
        assert len(f.read().strip().splitlines()) == 2  # the header and the first iteration's row
    assert resumed["quickstart"]["state"] == "done" and resumed["quickstart"]["seconds"] > stopped["quickstart"]["seconds"]
    summary = open(os.path.join(out, "REPORT.md")).read()
    assert "| quickstart | done |" in summary and "jax " in summary and "Command: `python -m experiments.reproduce" in summary
    assert "[quickstart/report.md](quickstart/report.md)" in summary
    before = eval_mtimes(out)
    again = reproduce.reproduce(ReproduceConfig(out=out, only=("quickstart",), smoke=True))
    assert again == resumed and eval_mtimes(out) == before  # finished: not trained again


def test_pack_leaves_out_checkpoints_and_refuses_a_pack_over_the_limit(stopped_then_resumed, tmp_path):
    out = stopped_then_resumed[0]
    path = str(tmp_path / "result.tgz")
    size = reproduce.pack(out, path)
    assert 0 < size < reproduce.PACK_LIMIT_BYTES
    with tarfile.open(path) as tar:
        names = tar.getnames()
    assert "./quickstart/eval.csv" in names and "./reproduce.json" in names and "./REPORT.md" in names
    assert not any("checkpoints" in n or "tensorboard" in n for n in names)
    with pytest.raises(ValueError, match=r"over 0 MiB; largest: \./quickstart/"):
        reproduce.pack(out, str(tmp_path / "big.tgz"), limit_bytes=100)
    assert not os.path.exists(tmp_path / "big.tgz")


def test_a_merged_result_replaces_the_unfinished_run_and_nothing_trains_twice(stopped_then_resumed, tmp_path):
    out, partial, _, _ = stopped_then_resumed
    path = str(tmp_path / "result.tgz")
    reproduce.pack(out, path)
    counts = reproduce.merge(path, partial)
    assert counts["runs_replaced"] == 1  # the partial quickstart run, by the finished one
    assert reproduce.read_state(partial)["quickstart"]["state"] == "done"
    with open(os.path.join(out, "quickstart", "eval.csv")) as f, open(os.path.join(partial, "quickstart", "eval.csv")) as g:
        assert f.read() == g.read()
    before = eval_mtimes(partial)
    state = reproduce.reproduce(ReproduceConfig(out=partial, only=("quickstart",), smoke=True))
    assert state["quickstart"]["state"] == "done" and eval_mtimes(partial) == before
    assert reproduce.merge(path, partial)["runs_replaced"] == 1  # merging twice changes nothing else
