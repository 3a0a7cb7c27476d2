"""A training process reuses the memory its minibatches free (ism_lab/rl/memory.py): an
update of the default network takes almost no fresh pages from the kernel, where glibc's
own settings give the freed activations and gradients back and fault them in again
(about 1,200 pages a minibatch)."""

import json
import subprocess
import sys

import pytest

# One update of the default config (cnn, ISM-Shared) after one of warm-up, in a process
# of its own; argv[1] "default" leaves glibc's malloc as it is. Prints the page faults.
UPDATE = """
import json, resource, sys, tempfile
import torch
import ism_lab.rl.memory as memory
if sys.argv[1] == "default":
    memory._done = False  # as if it had been tried: the Trainer leaves malloc alone
from ism_lab.config import load_experiment
from ism_lab.rl.runs import RunDir
from ism_lab.rl.trainer import Trainer
torch.set_num_threads(1)
cfg = load_experiment(None, overrides={"ppo.n_envs": 4, "ppo.buffer_size": 1024, "ppo.max_steps": 100000})
with tempfile.TemporaryDirectory() as tmp:
    run = RunDir("m", root=tmp)
    run.create(cfg.model_dump(mode="json"))
    trainer = Trainer(cfg, run, device="cpu")
    trainer.update()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    trainer.update()
    print(json.dumps(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before))
"""


def faults(mode: str) -> int:
    done = subprocess.run([sys.executable, "-c", UPDATE, mode], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="mallopt is glibc's (Linux)")
def test_an_update_reuses_the_memory_its_minibatches_free():
    from ism_lab.rl.memory import _mallopt

    if not _mallopt():
        pytest.skip("this C library has no mallopt (not glibc)")
    default = faults("default")
    # the best of three: on a busy machine a thread that finds malloc's main arena locked
    # gets another arena, whose pages are fresh (measured under a load of 5 on 2 cores:
    # 27 to 1,228 faults, against 2,404 without the setting); the setting shows where
    # the threads keep to their arenas, and a setting that did nothing fails all three
    kept = min(faults("keep") for _ in range(3))
    # one minibatch x 3 epochs: glibc's defaults fault some 3,000 pages in again
    assert default > 1_000, f"glibc's defaults faulted only {default} pages: the test shows no difference any more"
    assert kept < default / 5, f"{kept} page faults in an update with freed memory kept ({default} without)"
