"""Players: a policy together with its own experiment (layout, mode, world with its
occlusion, ISM settings, network to the hub) and its own random generator.

A trained player samples its actions with a `torch.Generator` of its own, and a scripted
one has its own numpy generator, so two floors played by the same policy with the same
seed draw the same actions whatever else runs in the process (the arena's "same policy,
same numbers" rests on it). `fresh(seed)` gives another player of the same policy
(the network is shared, read-only) with a new generator.

A trained policy plays only in the observation space it was trained on: `check_fits`
refuses a world whose observations have another size or layout, naming both.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ism_lab.config import ExperimentConfig, load_experiment, validate_section
from ism_lab.env import BatchEnv, observation_layout, observation_size
from ism_lab.errors import UserError
from ism_lab.methods import on_the_radio
from ism_lab.policies import make_scripted
from ism_lab.rl.evaluate import TrainedPolicy, load_run
from ism_lab.rl.fits import LAYOUT, SIZE, observation_misfit
from ism_lab.theatre.catalog import SCRIPTED, PolicyEntry, builtin_entries, scan_path


class Player:
    """One policy ready to act on a floor: `act(obs [E, N, D], links) -> actions [E, N, 4]`
    (`links` [E, N, N], who hears whom this decision: the env's, which a CommNet needs)."""

    def __init__(
        self,
        name: str,
        cfg: ExperimentConfig,
        *,
        entry: PolicyEntry | None = None,
        net=None,
        scripted: str | None = None,
        deterministic: bool = False,
        seed: int = 0,
        steps: int | None = None,
    ):
        if (net is None) == (scripted is None):
            raise ValueError("a player has either a network or a scripted policy")
        self.name, self.cfg, self.entry = name, cfg, entry
        self.net, self.scripted, self.deterministic, self.seed = net, scripted, bool(deterministic), int(seed)
        self.steps = steps
        if net is not None:
            self.policy = TrainedPolicy(
                net, deterministic=self.deterministic, name=name, generator=torch.Generator().manual_seed(self.seed)
            )
        else:
            s = cfg.world.sensing
            assert scripted is not None, "a player without a network plays a scripted policy"
            self.policy = make_scripted(scripted, seed=self.seed, cells=s.cells, cell=s.cell)

    # what the player is
    @property
    def kind(self) -> str:
        return "trained" if self.net is not None else "scripted"

    @property
    def mode(self) -> str:
        return self.cfg.mode

    @property
    def layout(self) -> str:
        return self.cfg.layout

    @property
    def obs_dim(self) -> int | None:
        """The observation size the policy needs; None: any (scripted policies read only
        the local grid, which every mode has)."""
        return self.net.obs_dim if self.net is not None else None

    def describe(self) -> dict:
        c = self.cfg
        return {
            "name": self.name,
            "kind": self.kind,
            "path": str(self.entry.path) if self.entry and self.entry.path else None,
            "trained_layout": c.layout if self.kind == "trained" else None,
            "mode": c.mode,
            "encoder": c.ppo.encoder if self.kind == "trained" else None,
            "comm": c.comm.model_dump(mode="json") if on_the_radio(c.mode) else None,
            "occlusion": c.world.sensing.occlusion,
            "steps": self.steps,
            "actions": ("deterministic" if self.deterministic else "sampled") if self.kind == "trained" else "scripted",
            "seed": self.seed,
        }

    # new players of the same policy
    def fresh(self, seed: int) -> "Player":
        """The same policy (the same network object) with its own generator from `seed`."""
        return Player(
            self.name,
            self.cfg,
            entry=self.entry,
            net=self.net,
            scripted=self.scripted,
            deterministic=self.deterministic,
            seed=seed,
            steps=self.steps,
        )

    def on_world(self, cfg: ExperimentConfig) -> "Player":
        """A scripted player takes another experiment's world and layout, keeping its own
        mode and network (it reads only the local grid, so no world is foreign to it); a
        trained player keeps its own and is returned as it is."""
        if self.kind == "trained":
            return self
        own = cfg.model_copy(update={"mode": self.cfg.mode, "comm": self.cfg.comm})
        return Player(self.name, own, entry=self.entry, scripted=self.scripted, seed=self.seed)

    # playing
    def check_fits(self, env: BatchEnv) -> None:
        """Refuse a world whose observations this policy was not trained on."""
        if self.net is None:
            return
        misfit = observation_misfit(self.net.spec(), env.obs_dim, env.obs_layout)
        if misfit == SIZE:
            raise UserError(
                f"{self.name} was trained on observations of size {self.net.obs_dim} ({self.cfg.mode} "
                f"mode), but this world gives {env.obs_dim} ({env.mode} mode): play it in its own mode "
                "and ISM settings"
            )
        if misfit == LAYOUT:
            raise UserError(
                f"{self.name} reads observations laid out as {self.net.layout}, but this world's are {env.obs_layout}"
            )

    def make_env(
        self,
        *,
        layout: str | None = None,
        n_robots: int | None = None,
        seed: int = 0,
        respawn_seed: int | None = None,
        n_envs: int = 1,
    ) -> BatchEnv:
        """A world in this player's own experiment (layout, mode, world, ISM, network to
        the hub); the layout and team size may be changed. Checked to fit the policy."""
        c = self.cfg
        env = BatchEnv(
            c.world,
            c.ism,
            layout=layout or c.layout,
            mode=c.mode,
            n_envs=n_envs,
            n_robots=n_robots or c.world.n_robots,
            seed=seed,
            comm=c.comm,
            respawn_seed=respawn_seed,
        )
        self.check_fits(env)
        return env

    def act(self, obs: np.ndarray, links: np.ndarray | None = None) -> np.ndarray:
        if self.net is None:
            return self.policy(obs)
        if obs.shape[-1] != self.net.obs_dim:
            raise UserError(f"{self.name} needs observations of size {self.net.obs_dim}, got {obs.shape[-1]}")
        return self.policy(obs, links)


# ----------------------------------------------------------------------------- loading


def load_player(
    entry: PolicyEntry, *, experiment: ExperimentConfig | None = None, seed: int = 0, deterministic: bool = False
) -> Player:
    """A player for a catalog entry. A trained run brings its own experiment (and the
    policy is read now, so a corrupt one is refused here); a scripted policy takes the
    baseline's sweep experiment, else `experiment`, else the default experiment."""
    entry.check_playable()
    if entry.kind == "scripted":
        script = entry.key.rsplit(":", 1)[-1]
        if script not in SCRIPTED:
            raise UserError(f"unknown scripted policy {script!r}; use one of: {', '.join(SCRIPTED)}")
        if entry.config:
            cfg = validate_section(ExperimentConfig, entry.config, f"the sweep of {entry.path}")
        else:
            cfg = experiment if experiment is not None else load_experiment()
        return Player(entry.name, cfg, entry=entry, scripted=script, seed=seed)
    return _trained_player(entry, seed, deterministic)


def _trained_player(entry: PolicyEntry, seed: int, deterministic: bool) -> Player:
    assert entry.path is not None, "a trained policy's entry names its run folder"
    cfg, net, record = load_run(str(Path(entry.path).resolve()))
    own = observation_size(observation_layout(cfg.world, cfg.ism, cfg.mode))
    if observation_misfit(net.spec(), own) is not None:
        raise UserError(
            f"the policy in {entry.path} reads observations of size {net.obs_dim}, but its own "
            f"config.yaml ({cfg.mode} mode) gives {own}: the policy and the config do not belong together"
        )
    if record.get("mode") not in (None, cfg.mode):
        raise UserError(
            f"the policy in {entry.path} was trained in {record['mode']} mode, but its config.yaml says {cfg.mode}"
        )
    return Player(
        entry.name,
        cfg,
        entry=entry,
        net=net,
        deterministic=deterministic,
        seed=seed,
        steps=int(record.get("steps") or 0),
    )


def entry_for(text: str | Path) -> PolicyEntry:
    """The catalog entry a command line names: `random`, `greedy`, or one run folder."""
    raw = str(text).strip()
    if raw in SCRIPTED:
        return [e for e in builtin_entries() if e.name == raw][0]
    path = Path(raw).expanduser()
    if "/" not in raw and not path.exists():
        from ism_lab.rl.runs import RUNS_ROOT

        path = RUNS_ROOT / raw  # a bare name is a run under runs/, as for every other command
    entries = [e for e in scan_path(path) if e.kind == "trained"]
    if len(entries) != 1:
        raise UserError(
            f"{raw} holds {len(entries)} trained policies: name one run folder "
            f"(e.g. {entries[0].path if entries else raw + '/runs/NAME'}), or random / greedy"
        )
    return entries[0]


def player_for(
    text: str | Path, *, experiment: ExperimentConfig | None = None, seed: int = 0, deterministic: bool = False
) -> Player:
    return load_player(entry_for(text), experiment=experiment, seed=seed, deterministic=deterministic)
