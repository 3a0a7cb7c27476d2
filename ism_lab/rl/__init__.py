"""Learning: PPO with one actor-critic shared by all robots of a team (SPEC section 7),
the run folders it writes, and evaluation.

    networks.py   actor-critic, the MultiDiscrete distribution, the cnn / mlp encoders
    rollout.py    collecting a batch of decisions from BatchEnv
    normalise.py  value normalisation
    trainer.py    one training run, one update at a time (ism-lab train and the dashboard)
    memory.py     a training process keeps the memory its minibatches free (no page faults)
    ppo.py        the PPO update and `train`, the loop of `ism-lab train`, read top to bottom
    ctrl_c.py     a Ctrl+C that is never lost
    export.py     ONNX export
    runs.py       run folders (config, metrics, checkpoints, policy, summary)
    loggers.py    the trackers a run logs to: tensorboard, csv, wandb, mlflow (--logger)
    evaluate.py   a trained policy or a scripted baseline on unseen team sizes

The hyperparameters are data (`ism_lab.ppo_config`). docs/ppo.md explains the choices and
the measurements.
"""
