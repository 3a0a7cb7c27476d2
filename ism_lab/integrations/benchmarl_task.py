"""ISM Lab as a BenchMARL task: the field's library trains on our worlds.

    from ism_lab.integrations.benchmarl_task import IsmLabTask, mappo_experiment
    task = IsmLabTask.OPEN.get_task({"mode": "shared"})   # or .get_task() for the defaults
    experiment = mappo_experiment(task, folder="/tmp/bm", max_iters=10)
    experiment.run()

A task is a layout (OPEN, SIMPLE_WALLS, OFFICE); its config (every key optional):

    config     experiment YAML of ours (default: static_configs/experiments/default.yaml):
               world, ISM, network model (comm); its ppo: section is not used
    overrides  dotted keys on top of it, as `--set` takes them ({"world.n_packages": 30})
    mode       local | global | shared (default: the experiment's); passed through to
               BatchEnv, so a mode added there works here
    n_robots   robots per team (default: the experiment's)
    state      null: BenchMARL's MAPPO critic reads every robot's observation (its
               default); "team": a compact team state instead (env/torchrl_env.py's
               `team_state`)

BenchMARL's discrete-action algorithms take one categorical action per agent, so each
robot acts in the 54 joint actions of our four branches (3 x 3 x 3 x 2), decoded by the
env. Seeds: the experiment's seed seeds the worlds (BatchEnv's seeding). No YAML under
BenchMARL's conf/ is needed: `get_task()` without a config takes the defaults above, and
`get_from_yaml(path)` reads a YAML of those keys. Hydra's `benchmarl/run.py` does not list
this task (BenchMARL's registry is its own); use the Python API.

Needs the optional extra: pip install -e ".[benchmarl]" (bash scripts/setup.sh --benchmarl).
"""

from __future__ import annotations

import copy
import math
import time
from typing import Any, Callable

from benchmarl.environments import Task, TaskClass
from benchmarl.experiment import Callback
from benchmarl.utils import _read_yaml_config
from torchrl.data import Composite
from torchrl.envs import EnvBase

from ism_lab.config import load_experiment
from ism_lab.env.torchrl_env import GROUP, IsmLabEnv, make_torchrl_env
from ism_lab.errors import UserError

TASK_KEYS = ("config", "overrides", "mode", "n_robots", "state")
# ours: quiet and file-free beyond the experiment's folder (BenchMARL writes config.pkl there)
QUIET = {
    "loggers": [],
    "create_json": False,
    "evaluation": False,
    "render": False,
    "checkpoint_interval": 0,
    "checkpoint_at_end": False,
}


class IsmLabClass(TaskClass):
    """How BenchMARL builds one of our tasks (`TaskClass`'s interface)."""

    def __init__(self, name: str, config: dict[str, Any] | None):
        config = dict(config or {})
        unknown = sorted(set(config) - set(TASK_KEYS))
        if unknown:
            raise UserError(f"unknown ISM Lab task key(s) {', '.join(unknown)}; use: {', '.join(TASK_KEYS)}")
        super().__init__(name, config)

    @property
    def layout(self) -> str:
        return self.name.lower()

    def experiment_config(self):
        """Our ExperimentConfig for this task: the YAML, the overrides, this task's layout."""
        overrides = {**(self.config.get("overrides") or {}), "layout": self.layout, "mode": self.config.get("mode")}
        if self.config.get("n_robots") is not None:
            overrides["world.n_robots"] = int(self.config["n_robots"])
        return load_experiment(self.config.get("config"), overrides=overrides)

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device) -> Callable[[], EnvBase]:
        if continuous_actions:
            raise UserError("ISM Lab's actions are discrete (four branches, 54 joint actions)")
        cfg = self.experiment_config()
        state = self.config.get("state")
        return lambda: make_torchrl_env(cfg, n_envs=num_envs, seed=seed, state=state, device=device)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def max_steps(self, env: IsmLabEnv) -> int:
        return env.episode_length

    def has_render(self, env: EnvBase) -> bool:
        return True  # IsmLabEnv.render: BenchMARL's evaluation videos (experiment.render)

    def group_map(self, env: IsmLabEnv) -> dict[str, list[str]]:
        return {GROUP: env.agent_names}

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        if "state" in spec.keys():
            del spec["state"]
        return spec

    def state_spec(self, env: EnvBase) -> Composite | None:
        spec = env.full_observation_spec_unbatched
        return Composite(state=spec["state"].clone()) if "state" in spec.keys() else None

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "ism_lab"


class IsmLabTask(Task):
    """Our layouts as BenchMARL tasks."""

    OPEN = None
    SIMPLE_WALLS = None
    OFFICE = None

    @staticmethod
    def associated_class():
        return IsmLabClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with the config of `path` (a YAML of TASK_KEYS), or the defaults."""
        return self.get_task(config=_read_yaml_config(path) if path else {})


def mappo_experiment(
    task: TaskClass,
    folder,
    *,
    max_iters: int,
    seed: int = 0,
    callbacks=(),
    experiment: dict[str, Any] | None = None,
    algorithm: dict[str, Any] | None = None,
    model: dict[str, Any] | None = None,
):
    """BenchMARL's MAPPO on `task` with BenchMARL's own defaults (its conf/ YAMLs: MAPPO,
    the MLP of 256 x 256 tanh for actor and critic, the base experiment), for `max_iters`
    iterations, quiet (QUIET). `experiment`, `algorithm`, `model`: fields of BenchMARL's
    ExperimentConfig, MappoConfig and MlpConfig to change (e.g. {"lr": 3e-4})."""
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    exp_cfg = ExperimentConfig.get_from_yaml()
    for key, value in {
        **QUIET,
        "max_n_frames": None,
        "max_n_iters": int(max_iters),
        "save_folder": str(folder),
        **(experiment or {}),
    }.items():
        setattr(exp_cfg, key, value)
    algo_cfg = MappoConfig.get_from_yaml()
    for key, value in (algorithm or {}).items():
        setattr(algo_cfg, key, value)
    model_cfg = MlpConfig.get_from_yaml()
    for key, value in (model or {}).items():
        setattr(model_cfg, key, value)
    return Experiment(
        task=task,
        algorithm_config=algo_cfg,
        model_config=model_cfg,
        critic_model_config=copy.deepcopy(model_cfg),
        seed=seed,
        config=exp_cfg,
        callbacks=list(callbacks),
    )


class Recorder(Callback):
    """What a run did, for tests and the benchmark: when each batch was collected and each
    update ended (perf_counter), world steps collected, and per iteration the mean reward
    per robot and step and the mean losses. (Module level: BenchMARL pickles its
    callbacks into the experiment's folder.)"""

    def __init__(self):
        super().__init__()
        self.collected: list[float] = []
        self.trained: list[float] = []
        self.frames = 0
        self.rewards: list[float] = []
        self.losses: list[dict[str, float]] = []

    def on_batch_collected(self, batch) -> None:
        self.collected.append(time.perf_counter())
        self.frames += batch.numel()
        self.rewards.append(float(batch.get(("next", GROUP, "reward")).mean()))

    def on_train_end(self, training_td, group: str) -> None:
        self.trained.append(time.perf_counter())
        self.losses.append(
            {
                key: float(training_td.get(key).mean())
                for key in ("loss_objective", "loss_critic", "loss_entropy")
                if key in training_td.keys()
            }
        )

    def finite(self) -> bool:
        """Every recorded reward and loss is a finite number."""
        values = self.rewards + [v for row in self.losses for v in row.values()]
        return bool(values) and all(math.isfinite(v) for v in values)
