"""Helpers of the tests that train smoke runs through the CLI and compare their metrics."""

import numpy as np

from mrpm_cli.cli.app import main
from mrpm_cli.runs.h5 import read_table


def train(args, capsys):
    code = main(["train", "--preset", "smoke", "-q", *args])
    out, err = capsys.readouterr()
    return code, out, err


def metrics(run):
    cols, _ = read_table(run / "metrics.h5")
    cols.pop("wall_time")
    return cols


def assert_same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def train_resume(run, generations, capsys):
    code = main(["train", "--resume", str(run), "--generations", str(generations), "-q"])
    out, err = capsys.readouterr()
    return code, out, err


def assert_resume_equals_one_go(settings, tmp_path, capsys):
    """Smoke runs with ``--set`` ``settings``: 2 generations resumed to 4 give the metrics
    of 4 in one go."""
    sets = [a for s in settings for a in ("--set", s)]
    one, two = tmp_path / "one", tmp_path / "two"
    assert train([*sets, "--generations", "4", "--out", str(one)], capsys)[0] == 0
    assert train([*sets, "--generations", "2", "--out", str(two)], capsys)[0] == 0
    code, _, err = train_resume(two, 4, capsys)
    assert code == 0, err
    assert_same(metrics(one), metrics(two))
