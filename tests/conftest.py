import os

import torch

# One torch thread per test, and per process a test starts (the CLI in a subprocess, a
# sweep's pool, Ray): the suite runs a worker per core, and torch's default two threads
# run many times slower beside a busy core.
os.environ["OMP_NUM_THREADS"] = "1"
torch.set_num_threads(1)
