"""`ism-lab export-onnx`: onnxruntime gives the torch policy's logits on real observations,
for both encoders (mlp and cnn)."""

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.env import BatchEnv
from ism_lab.rl.evaluate import load_run
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir


@pytest.mark.parametrize("encoder", ["mlp", "cnn"])
def test_onnx_logits_match_torch(tmp_path, monkeypatch, capsys, encoder):
    monkeypatch.chdir(tmp_path)
    overrides = {
        "world.n_robots": 3,
        "mode": "shared",
        "ppo.n_envs": 2,
        "ppo.time_horizon": 32,
        "ppo.batch_size": 96,
        "ppo.max_steps": 384,
        "ppo.encoder": encoder,
    }
    cfg = load_experiment(None, overrides=overrides)
    run = RunDir("onnx")
    run.create(cfg.model_dump(mode="json"))
    train(cfg, run, progress=False)

    assert main(["export-onnx", "--run", "runs/onnx"]) == 0
    assert "policy.onnx" in capsys.readouterr().out
    model = onnx.load(str(run.onnx_path))
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["mode"] == "shared" and meta["nvec"] == "3,3,3,2" and meta["obs_dim"] == "808"

    # real observations after some steps, for several batch sizes
    env = BatchEnv(cfg.world, cfg.ism, layout="office", mode="shared", n_envs=4, n_robots=3, seed=3)
    obs = env.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, *_ = env.step(rng.integers(0, env.action_nvec, size=(4, 3, 4)))
    flat = obs.reshape(-1, obs.shape[-1]).astype(np.float32)

    _, net, _ = load_run("onnx")
    with torch.no_grad():
        ref = net(torch.from_numpy(flat))[0].numpy()
    session = ort.InferenceSession(str(run.onnx_path), providers=["CPUExecutionProvider"])
    for batch in (flat, flat[:1], flat[:5]):
        logits, actions = session.run(["logits", "actions"], {"obs": batch})
        np.testing.assert_allclose(logits, ref[: len(batch)], rtol=1e-4, atol=1e-5)
        parts = np.split(logits, np.cumsum([3, 3, 3])[:], axis=1)
        np.testing.assert_array_equal(actions, np.stack([p.argmax(1) for p in parts], 1))
    assert np.abs(ref).max() > 0  # a real, non-trivial policy
