import os

import pytest
import torch

from mrpm_cli import paths

# One torch thread per test, and per process a test starts (the CLI in a subprocess, a
# sweep's pool, Ray): the suite runs a worker per core, and torch's default two threads
# run many times slower beside a busy core.
os.environ["OMP_NUM_THREADS"] = "1"
torch.set_num_threads(1)


@pytest.fixture
def full_disk(monkeypatch):
    """``full_disk(name)``: from now on every write of a file named ``name`` (or starting
    with it) fails with the kernel's ENOSPC: its temporary file is a link to /dev/full."""
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    made = paths.temporary_name

    def arm(prefix):
        def temporary(path):
            tmp = made(path)
            if path.name.startswith(prefix):
                tmp.parent.mkdir(parents=True, exist_ok=True)
                tmp.symlink_to("/dev/full")
            return tmp

        monkeypatch.setattr(paths, "temporary_name", temporary)
    return arm
