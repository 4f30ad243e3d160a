"""Worker processes leave Ctrl-C to the parent, which saves a checkpoint and then closes them."""

import functools
import os
import signal
import time

import numpy as np

from agents.toy_env import make_toy
from agents.vec_env import make_vec_env


def test_workers_survive_sigint_and_keep_answering():
    fn = functools.partial(make_toy, n_agents=2, max_cycles=5)
    venv = make_vec_env(fn, n_copies=2, n_processes=2, start_method="fork")
    try:
        venv.reset()
        for proc in venv._procs:
            os.kill(proc.pid, signal.SIGINT)  # what Ctrl-C sends to every process of the group
        time.sleep(0.5)
        assert all(proc.is_alive() for proc in venv._procs)
        obs, *_ = venv.step(np.zeros((venv.num_envs, 3), np.float32))
        assert obs.shape[0] == 4  # 2 copies x 2 agents
    finally:
        venv.close()
