"""One mode's PPO training, driven one update at a time so that live changes (team
size, layout, pause, new run, checkpoints) can land between updates.

It is `ism_lab.rl.ppo.train` taken apart: the same pieces (Collector, ppo_update, the
annealing, Counters, snapshot/restore) and the same run-folder files, so a dashboard
run can be resumed or evaluated by the ordinary commands. `train` itself runs its loop
to the end and cannot take a new team or layout mid-run, hence this driver.

Runs in the trainer process: never imports viser.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from ism_lab.config import ExperimentConfig
from ism_lab.errors import UserError
from ism_lab.dashboard.memory import release_memory
from ism_lab.rl import ppo
from ism_lab.rl.networks import ActorCritic
from ism_lab.rl.rollout import Collector, EpisodeLog, Rollout
from ism_lab.rl.runs import CHECKPOINT_FORMAT, RunDir, load_torch_file


def new_run_name(root: Path, mode: str, layout: str) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = f"{mode}_{Path(layout).stem}_{stamp}"
    name, k = base, 1
    while (root / name).exists():
        k += 1
        name = f"{base}-{k}"
    return name


class TrainingSession:
    def __init__(self, cfg: ExperimentConfig, runs_root: Path, device: str | None = None) -> None:
        self.cfg = cfg
        self.pc = cfg.ppo
        self.root = Path(runs_root)
        self.dev = ppo.resolve_device(device or self.pc.device)
        self.completed = False
        self.episodes_total = 0
        self.run: RunDir | None = None
        self.net: ActorCritic | None = None
        self.new_run(cfg.seed)

    # -- building -------------------------------------------------------------------------
    @property
    def meta(self) -> dict:
        return {"mode": self.cfg.mode, "layout": self.cfg.layout, "n_robots": self.cfg.world.n_robots,
                "obs_dim": int(self.env.obs_dim), "seed": self.cfg.seed, "config_name": self.cfg.name}

    def _build_env(self) -> None:
        """Worlds, collector and buffer for the current team and layout; keeps the network.
        The batch keeps about `buffer_size` agent steps per update whatever the team."""
        n_robots = self.cfg.world.n_robots
        if getattr(self, "env", None) is not None:  # a live change: drop the old worlds first
            self.env = self.collector = self.buf = None
            release_memory()
        self.n_envs = self.pc.envs_for(n_robots)
        self.env = ppo.make_env(self.cfg, self.n_envs, ppo.env_seed(self.cfg.seed, self.counters.steps))
        if self.net is None:
            self.net = ActorCritic.for_env(self.pc, self.env.obs_layout, self.env.action_nvec).to(self.dev)
        self.collector = Collector(self.env, self.net, self.value_norm, self.pc.gamma, self.dev)
        self.batch_steps = self.n_envs * n_robots * self.pc.time_horizon
        self.buf = Rollout.allocate(self.pc.time_horizon, self.n_envs * n_robots, int(self.env.obs_dim),
                                    len(self.env.action_nvec), self.dev)

    def new_run(self, seed: int) -> None:
        """A fresh network and run folder (the previous run is closed with a checkpoint)."""
        if self.run is not None:
            self.close("stopped")
        self.cfg = self.cfg.model_copy(update={"seed": int(seed)})
        torch.manual_seed(self.cfg.seed)
        np.random.seed(self.cfg.seed % 2**32)
        self.counters = ppo.Counters(next_summary=self.pc.summary_freq, next_checkpoint=self.pc.checkpoint_interval)
        self.run = RunDir(new_run_name(self.root, self.cfg.mode, self.cfg.layout), root=self.root)
        self.run.create(self.cfg.model_dump(mode="json"))
        self.net = None  # _build_env makes a fresh one
        self.value_norm = ppo.make_value_norm(self.pc)
        self._build_env()
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=self.pc.learning_rate, eps=self.pc.adam_eps)
        self.run.open_tensorboard()
        self.boundary = ppo.snapshot(self.net, self.optimizer, self.value_norm, self.counters)
        self.window = EpisodeLog()
        self.window_updates: list = []
        self.window_start = (0, time.perf_counter())
        self.best = self.last = float("nan")
        self.episodes_total = 0
        self.completed = False
        self.resume_clock()
        self.write_summary("running")

    def resume_clock(self) -> None:
        """Paused time is not training time (wall_time, steps/s)."""
        self.t_last = time.perf_counter()
        self.window_start = (self.counters.steps, self.t_last)

    # -- live changes ---------------------------------------------------------------------
    def configure(self, team_size: int | None = None, layout: str | None = None, comm: dict | None = None,
                  occlusion: bool | None = None) -> None:
        """Live changes, all checked before any is made (a refusal changes nothing). A new
        team or layout rebuilds the worlds; a new network or occlusion alone retargets the
        running worlds, so their episodes go on."""
        from ism_lab.config import CommConfig, validate_section

        update, world = {}, self.cfg.world
        if layout is not None and layout != self.cfg.layout:
            from ism_lab.layouts import load_layout

            load_layout(layout, floor=self.cfg.world.floor)  # refuse a bad layout before changing anything
            update["layout"] = layout
        if team_size is not None and int(team_size) != world.n_robots:
            world = world.model_copy(update={"n_robots": int(team_size)})
        if occlusion is not None and bool(occlusion) != world.sensing.occlusion:
            sensing = world.sensing.model_copy(update={"occlusion": bool(occlusion)})
            world = world.model_copy(update={"sensing": sensing})
        if world is not self.cfg.world:
            update["world"] = world
        if comm is not None:
            new_comm = validate_section(CommConfig, comm, "comm")
            if new_comm != self.cfg.comm:
                update["comm"] = new_comm
        if not update:
            return
        cfg = self.cfg.model_copy(update=update)
        cfg.comm.check_team(cfg.world.n_robots)
        rebuild = "layout" in update or cfg.world.n_robots != self.cfg.world.n_robots
        self.cfg = cfg
        if rebuild:
            self._build_env()
        else:
            if cfg.world.sensing.occlusion != self.env.world_cfg.sensing.occlusion:
                self.collector.replace_obs(self.env.set_occlusion(cfg.world.sensing.occlusion))
            if cfg.comm != self.env.comm:
                self.collector.replace_obs(self.env.set_comm(cfg.comm))
        self.run.write_config(self.cfg.model_dump(mode="json"))  # what eval/resume rebuild from

    def record_event(self, event: dict) -> None:
        """events.jsonl: every live change with the step it happened at, so a curve can
        be read against what changed in the world."""
        row = {"step": self.counters.steps, "wall_time": round(self.counters.wall_time, 3),
               "time": time.strftime("%Y-%m-%dT%H:%M:%S"), **event}
        with open(self.run.path / "events.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")

    # -- one update (ism_lab.rl.ppo.train, steps 1-5) --------------------------------------
    def update(self) -> dict | None:
        """Collect and learn once. Returns the metrics row when a summary window closed."""
        pc, c = self.pc, self.counters
        lr = ppo.decayed(pc.learning_rate_schedule, pc.learning_rate, pc.learning_rate_min, c.steps, pc.max_steps)
        clip = ppo.decayed(pc.epsilon_schedule, pc.epsilon, pc.epsilon_min, c.steps, pc.max_steps)
        beta = ppo.decayed(pc.beta_schedule, pc.beta, pc.beta_min, c.steps, pc.max_steps)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        self.collector.log = EpisodeLog()
        self.collector.collect(self.buf)
        stats = (ppo.ppo_update(self.net, self.optimizer, self.collector.dist, self.value_norm, self.buf, pc,
                                clip, beta) if self.buf.finite else None)
        if stats is None:
            ppo.restore(self.boundary, self.net, self.optimizer, self.value_norm, with_rng=False)
            c.skipped_updates += 1
            self.run.log(f"skipped update at {c.steps} steps: NaN/Inf")
        else:
            self.window_updates.append(stats)
            c.updates += 1
        now = time.perf_counter()
        c.wall_time += now - self.t_last
        self.t_last = now
        c.steps += self.batch_steps
        log = self.collector.log
        for k in self.window.episodes:
            self.window.episodes[k] += log.episodes[k]
        self.window.step_reward_sum += log.step_reward_sum
        self.window.agent_steps += log.agent_steps
        self.episodes_total += sum(len(v) for v in log.episodes["reward"])

        row = None
        if c.steps >= c.next_summary:
            row = self._write_window(lr, clip, beta)
            c.next_summary = (c.steps // pc.summary_freq + 1) * pc.summary_freq
        due = c.steps >= c.next_checkpoint
        if due:
            c.next_checkpoint = (c.steps // pc.checkpoint_interval + 1) * pc.checkpoint_interval
        self.boundary = ppo.snapshot(self.net, self.optimizer, self.value_norm, c)
        if due:
            self.save_checkpoint()
            self.write_summary("running")
            release_memory()  # what hours of updates and live changes left free in the heap
        if c.steps >= pc.max_steps:
            self.completed = True
            self.run.save_policy(ppo.policy_record(self.boundary, self.meta))
            self.save_checkpoint()
            self.write_summary("completed")
        return row

    def _write_window(self, lr: float, clip: float, beta: float) -> dict:
        ep = self.window.take()
        now = time.perf_counter()
        c = self.counters
        row = {"steps": c.steps, "wall_time": round(c.wall_time, 3), "avg_reward": ep["reward"],
               "episode_length": ep["length"], "packages": ep["packages"], "trash_cleaned": ep["trash_cleaned"],
               "robots_shot": ep["robots_shot"], "trash_touched": ep["trash_touched"], "episodes": ep["episodes"],
               "step_reward": ep["step_reward"], "learning_rate": lr, "beta": beta, "epsilon": clip,
               "skipped_updates": c.skipped_updates,
               "steps_per_s": (c.steps - self.window_start[0]) / max(now - self.window_start[1], 1e-9)}
        for k in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"):
            vals = [getattr(u, k) for u in self.window_updates]
            row[k] = float(np.mean(vals)) if vals else float("nan")
        self.run.append_metrics(row)
        self.window_updates.clear()
        self.window_start = (c.steps, now)
        if math.isfinite(row["avg_reward"]):
            self.last = row["avg_reward"]
            self.best = row["avg_reward"] if not math.isfinite(self.best) else max(self.best, row["avg_reward"])
        return row

    # -- checkpoints and summary ------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        return self.run.save_checkpoint({**self.boundary, **self.meta}, keep=self.pc.keep_checkpoints)

    def load_checkpoint(self, path: str | Path) -> RunDir:
        """Resume the run the checkpoint belongs to, from that checkpoint (its metrics past
        that step are dropped, as `ism-lab train --resume` does). The path comes from a
        browser, so it must be a checkpoint of a run in this dashboard's runs folder."""
        path = Path(path)
        folder = path.parent.parent
        if path.parent.name != "checkpoints" or folder.parent.resolve() != self.root.resolve():
            raise UserError(f"{path} is not a checkpoint of a run in {self.root}: the dashboard loads only "
                            "its own runs' checkpoints")
        run = RunDir(folder.name, root=self.root)  # and the run's name follows the runs folder's rule
        state = load_torch_file(path, "checkpoint")
        if state.get("format") != CHECKPOINT_FORMAT:
            raise UserError(f"{path.name} is not an ism-lab PPO checkpoint")
        if state.get("spec") != self.net.spec():
            raise UserError(f"{path.name} holds a network {state.get('spec')} that does not fit mode "
                            f"{self.cfg.mode!r} (needs {self.net.spec()})")
        if run.path.resolve() != self.run.path.resolve():
            self.close("stopped")
            self.run = run
            self.run.write_config(self.cfg.model_dump(mode="json"))  # it goes on with today's settings
            self.run.open_tensorboard(purge_step=int(state["steps"]) + 1)
        try:
            ppo.restore(state, self.net, self.optimizer, self.value_norm, with_rng=False)
            self.counters = ppo.Counters(**state["counters"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise UserError(f"checkpoint {path.name} is corrupt ({type(exc).__name__}: {exc})") from None
        self.run.truncate_metrics(self.counters.steps)
        self.run.log(f"dashboard: loaded {path.name} at {self.counters.steps} steps")
        self.boundary = ppo.snapshot(self.net, self.optimizer, self.value_norm, self.counters)
        self.window = EpisodeLog()
        self.window_updates = []
        self.completed = self.counters.steps >= self.pc.max_steps
        rows = self.run.read_metrics()
        finite = [r["avg_reward"] for r in rows if math.isfinite(r.get("avg_reward", float("nan")))]
        self.best = max(finite) if finite else float("nan")
        self.last = finite[-1] if finite else float("nan")
        self.episodes_total = int(sum(r.get("episodes", 0) for r in rows if math.isfinite(r.get("episodes", 0))))
        self._build_env()
        self.resume_clock()
        return self.run

    def checkpoints(self) -> list[Path]:
        """Every checkpoint of this mode's runs under the runs folder, oldest run first."""
        out = []
        for d in sorted(self.root.glob(f"{self.cfg.mode}_*")):
            if d.is_dir():
                out += sorted((d / "checkpoints").glob("ckpt_*.pt"))
        return out

    def write_summary(self, status: str) -> None:
        c = self.counters
        ckpts = self.run.checkpoints()
        self.run.write_summary({
            "status": status, "name": self.run.name, "steps": c.steps, "updates": c.updates,
            "skipped_updates": c.skipped_updates, "wall_time": round(c.wall_time, 3),
            "steps_per_s": c.steps / c.wall_time if c.wall_time > 0 else None,
            "final_avg_reward": self.last, "best_avg_reward": self.best, "device": str(self.dev),
            "n_envs": self.n_envs, "batch_steps": self.batch_steps, "source": "ism-lab serve", **self.meta,
            "comm": self.cfg.comm.model_dump(mode="json"), "occlusion": self.cfg.world.sensing.occlusion,
            "checkpoint": ckpts[-1].name if ckpts else None})

    def close(self, status: str) -> None:
        """Keep what was learned: the partial window, a checkpoint and the summary."""
        if self.counters.steps > self.window_start[0] and self.window.agent_steps:
            self._write_window(float("nan"), float("nan"), float("nan"))
        if self.counters.steps > 0:
            self.save_checkpoint()
        self.write_summary("completed" if self.completed else status)
        self.run.close()

    def weights(self) -> dict:
        return {"spec": self.net.spec(), "steps": self.counters.steps,
                "state": {k: v.detach().cpu().numpy().copy() for k, v in self.net.state_dict().items()}}
