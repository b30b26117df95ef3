"""--logger tensorboard: the event file mirrors metrics.h5, once per generation, and a failing
event file never costs the HDF5 record."""

import sys

import numpy as np
import pytest

from mrpm_cli.cli.app import main
from mrpm_cli.runs.h5 import read_table
from mrpm_cli.runs.loggers import AXES, EVENTS, logged_generations, scalar_series

pytest.importorskip("tensorboard")

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402

TB = ["--logger", "tensorboard"]


def _train(args, capsys):
    code = main(["train", "--preset", "smoke", "-q", *args])
    return code, *capsys.readouterr()


def _resume(run, generations, capsys):
    code = main(["train", "--resume", str(run), "-g", str(generations), "-q", *TB])
    return code, *capsys.readouterr()


def assert_events_equal_metrics(run):
    """Every scalar of metrics.h5 under every axis, at that axis' step, once per generation."""
    cols, _ = read_table(run / "metrics.h5")
    events = EventAccumulator(str(run / EVENTS), size_guidance={"scalars": 0})
    events.Reload()
    series = scalar_series(cols)
    assert any(n.endswith("/0") for n in series) and "test_fitness" in series  # a vector
    assert set(events.Tags()["scalars"]) == {f"{a}/{n}" for a in AXES for n in series}
    for axis, column in AXES.items():
        steps = np.round(cols[column]).astype(int)
        for name, values in series.items():
            points = events.Scalars(f"{axis}/{name}")
            assert [p.step for p in points] == steps.tolist(), (axis, name)
            np.testing.assert_array_equal([p.value for p in points],
                                          values.astype(np.float32), err_msg=name)
    assert logged_generations(run / EVENTS) == cols["generation"].tolist()


def test_event_file_holds_the_metrics_columns(tmp_path, capsys):
    run = tmp_path / "run"
    code, _, err = _train(["-g", "3", "--out", str(run), *TB], capsys)
    assert code == 0, err
    assert len(read_table(run / "metrics.h5")[0]["generation"]) == 3
    assert_events_equal_metrics(run)


def test_resumed_runs_have_each_generation_once(tmp_path, capsys):
    """A resume continues the event files (a second file, the new generations only); a run
    killed between a metrics write and its checkpoint (its final checkpoint lost) trains a
    generation again, and the event files are written afresh: once each either way."""
    run = tmp_path / "run"
    assert _train(["-g", "3", "--out", str(run), *TB], capsys)[0] == 0
    code, _, err = _resume(run, 5, capsys)
    assert code == 0, err
    assert len(list((run / EVENTS).iterdir())) == 2
    assert_events_equal_metrics(run)

    (run / "checkpoints" / "gen-000000005.pt").unlink()  # killed after writing generation 4
    assert logged_generations(run / EVENTS) == [0, 1, 2, 3, 4]
    code, _, err = _resume(run, 6, capsys)
    assert code == 0, err
    assert read_table(run / "metrics.h5")[0]["generation"].tolist() == list(range(6))
    assert_events_equal_metrics(run)


def test_event_file_failure_is_one_line_and_keeps_metrics(tmp_path, capsys, monkeypatch):
    from torch.utils.tensorboard import SummaryWriter

    def refuse(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(SummaryWriter, "add_scalar", refuse)
    run = tmp_path / "run"
    code, _, err = _train(["-g", "4", "--out", str(run), *TB], capsys)
    assert code == 0
    assert err.count("\n") == 1 and err.startswith("mrpm: warning: cannot write the "
                                                   "TensorBoard event file")
    assert read_table(run / "metrics.h5")[0]["generation"].tolist() == [0, 1, 2, 3]


def test_missing_extra_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import fails
    for argv in (["train", "--preset", "smoke", "--out", str(tmp_path / "run")],
                 ["compare", "--preset", "smoke", "--methods", "mrpm", "--seeds", "1",
                  "--out", str(tmp_path / "sweep")]):
        assert main([*argv, *TB]) == 2
        err = capsys.readouterr().err
        assert err == "mrpm: error: --logger tensorboard needs TensorBoard: pip install " \
                      "'mrpm[tensorboard]'\n"
    assert not any(tmp_path.iterdir())
