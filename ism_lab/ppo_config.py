"""`PPOConfig`: every PPO hyperparameter, with the ML-Agents FoodCollector trainer's
values as defaults (SPEC section 7). The data layer, like `ism_lab.config`, which
imports it to validate the `ppo:` section of an experiment: pure data, no torch.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, model_validator

Schedule = Literal["linear", "constant"]
Pipeline = Literal["sync", "async"]


class PPOConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    # --- run length and bookkeeping (counted in agent steps: robot decisions, SPEC 7) ---
    max_steps: int = Field(2_500_000, ge=1, description="agent steps (robot decisions summed over robots and worlds)")
    summary_freq: int = Field(10_000, ge=1, description="agent steps per metrics row / TensorBoard point")
    checkpoint_interval: int = Field(500_000, ge=1, description="agent steps between checkpoints")
    keep_checkpoints: int = Field(5, ge=1, description="how many of the newest checkpoints to keep")

    # --- rollout: n_envs worlds x n_robots robots x time_horizon steps = one buffer ---
    buffer_size: int = Field(10_240, ge=1, description="agent steps collected per update")
    time_horizon: int = Field(64, ge=1, description="steps per robot before bootstrapping with the value")
    n_envs: int | None = Field(None, ge=1, description="parallel worlds; null: buffer_size / (n_robots * time_horizon)")

    # --- optimisation ---
    batch_size: int = Field(1024, ge=1, description="minibatch size (agent steps)")
    num_epoch: int = Field(3, ge=1)
    learning_rate: float = Field(3e-4, gt=0)
    learning_rate_schedule: Schedule = "linear"
    beta: float = Field(5e-3, ge=0, description="entropy bonus coefficient")
    beta_schedule: Schedule = "linear"
    epsilon: float = Field(0.2, gt=0, description="PPO clip range (policy and value)")
    epsilon_schedule: Schedule = "linear"
    # ML-Agents' floors for the linear decays (ModelUtils.DecayedValue in its PPO optimiser)
    learning_rate_min: float = Field(1e-10, ge=0)
    beta_min: float = Field(1e-5, ge=0)
    epsilon_min: float = Field(0.1, ge=0)
    lambd: float = Field(0.95, ge=0, le=1, description="GAE lambda")
    gamma: float = Field(0.99, ge=0, le=1)
    value_coef: float = Field(0.5, ge=0, description="weight of the value loss (ML-Agents: 0.5)")
    clip_value_loss: bool = True
    max_grad_norm: float = Field(0.5, gt=0, description="global gradient-norm clip")
    adam_eps: float = Field(1e-5, gt=0)
    normalize_advantage: bool = True
    normalize_value: bool = Field(True, description="learn the value of normalised returns (running mean/std)")

    # --- network: one actor-critic shared by all robots ---
    encoder: Literal["mlp", "cnn"] = Field(
        "mlp",
        description="mlp: the flat observation; cnn: conv stacks over "
        "the local grid and the ISM (ism_lab/rl/networks.py)",
    )
    cnn_channels: list[PositiveInt] = Field(
        [16, 32], min_length=2, max_length=2, description="channels of the two convolutions"
    )
    cnn_features: int = Field(64, ge=1, description="features each conv stack hands the trunk")
    hidden_units: int = Field(128, ge=1)
    num_layers: int = Field(2, ge=1)
    shared_trunk: bool = Field(True, description="actor and critic share the hidden layers (half the compute)")
    message_size: int = Field(
        16,
        ge=1,
        le=1024,
        description="mode commnet: floats in the message each robot sends its teammates every decision",
    )

    # --- execution ---
    device: Literal["auto", "cpu", "cuda"] = "auto"
    # One thread by default: measured on the shared 2-core machine, two OpenMP threads run
    # 1.5x faster on an idle machine but 5-8x slower whenever another process holds a core
    # (the workers spin at every barrier of the many small minibatch ops). See docs/ppo.md.
    torch_threads: int | None = Field(
        1,
        ge=1,
        description="torch CPU threads; null: all cores the process may use "
        "(async: per side, and null splits the cores in two)",
    )
    # sync: collect, then learn, in one process (the ML-Agents loop). async: a collector
    # process steps the worlds and acts with the last weights while this one learns, so
    # every buffer after the first is one update behind (metrics.csv's policy_lag); it
    # keeps two cores busy. See ism_lab/rl/pipeline.py and docs/ppo.md.
    pipeline: Pipeline = Field(
        "sync",
        description="sync: collect then learn; async: collect the next buffer in a "
        "second process while learning (one update of policy lag)",
    )

    @model_validator(mode="after")
    def _consistent(self) -> "PPOConfig":
        if self.batch_size > self.buffer_size:
            raise ValueError(f"batch_size ({self.batch_size}) is larger than buffer_size ({self.buffer_size})")
        for name in ("learning_rate", "beta", "epsilon"):
            if getattr(self, f"{name}_min") > getattr(self, name):
                raise ValueError(f"{name}_min is larger than {name}")
        return self

    def envs_for(self, n_robots: int) -> int:
        """Parallel worlds so that one rollout holds about `buffer_size` agent steps."""
        if self.n_envs is not None:
            return self.n_envs
        return max(1, round(self.buffer_size / (n_robots * self.time_horizon)))
