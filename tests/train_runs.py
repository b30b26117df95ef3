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
