"""Short training runs whose numbers must not change when the code only gets faster
(issue 27, point 2): the metrics.csv of each (timing columns aside) and a digest of the
final weights. `tests/test_same_bits.py` compares them with the references in
`tests/data/same_bits.json`, made by main at 91c82b4 (before the speed work) on the CI
machine's CPU kernels:

    /work/wt/base/.venv/bin/python tests/bit_exact_runs.py > tests/data/same_bits.json

The runs use only what every version of the package has (load_experiment, RunDir,
Trainer), so the same file runs against the old code and the new. Episodes are cut to
40 decisions so that ends of episodes, bootstrapping and the episode metrics happen.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile

# name -> experiment overrides (on the default config)
RUNS = {
    "cnn_shared": {"mode": "shared"},
    "mlp_local": {"mode": "local", "ppo.encoder": "mlp"},
    "cnn_mappo": {"mode": "mappo"},
    "mlp_commnet": {"mode": "commnet", "ppo.encoder": "mlp"},
    "cnn_global_office": {"mode": "global", "layout": "office"},
}
COMMON = {
    "seed": 3,
    "world.episode_length": 40,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.buffer_size": 512,
    "ppo.batch_size": 128,
    "ppo.max_steps": 1536,
    "ppo.summary_freq": 512,
    "ppo.checkpoint_interval": 100000,
    "ppo.torch_threads": 1,
    "ppo.device": "cpu",
}
TIMING = ("wall_time", "steps_per_s")


def run(name: str) -> dict:
    import torch

    from ism_lab.config import load_experiment
    from ism_lab.rl.runs import RunDir
    from ism_lab.rl.trainer import Trainer

    torch.set_num_threads(1)
    cfg = load_experiment(None, overrides={**COMMON, **RUNS[name]})
    with tempfile.TemporaryDirectory() as tmp:
        rd = RunDir("bits", root=tmp)
        rd.create(cfg.model_dump(mode="json"))
        trainer = Trainer(cfg, rd, device="cpu")
        while not trainer.completed:
            trainer.update()
        digest = hashlib.sha256()
        for key, value in sorted(trainer.net.state_dict().items()):
            digest.update(key.encode())
            digest.update(value.detach().cpu().contiguous().numpy().tobytes())
        trainer.close("completed")
        rows = [{k: v for k, v in row.items() if k not in TIMING} for row in rd.read_metrics()]
    return {"metrics": rows, "weights_sha256": digest.hexdigest()}


def environment() -> dict:
    """What the bits depend on besides the code: torch's version and the CPU kernels."""
    import torch

    return {"torch": torch.__version__, "cpu_capability": torch.backends.cpu.get_cpu_capability()}


if __name__ == "__main__":
    names = sys.argv[1:] or list(RUNS)
    out = {"environment": environment(), "runs": {n: run(n) for n in names}}
    print(json.dumps(out, indent=1, sort_keys=True, allow_nan=True))
