"""The arena: up to four policies side by side, one floor each, stepped in lockstep on
worlds built alike, so that what differs between the floors is the policy.

Every floor is a `BatchEnv` of one world with the same seed, respawn seed, layout, team
size and world settings: the same robot starts at every episode, the same items, and
the k-th respawn of every item slot at the same place on every floor (items.py's slot
streams). Each floor observes in its own policy's mode, network to the hub and
occlusion. Each floor's player gets its own generator from the same action seed, so the
same policy on two floors plays the same decisions and scores the same numbers to the
last digit.

Policies that cannot share a world are refused before anything is built, naming what
differs: any world setting other than occlusion and the team size (floor size, item
counts, episode length, rewards, physics), or different layouts without an arena layout
chosen. The team size is the arena's (default: the first trained policy's).
Scripted players take the world of the first trained one.

Numbers, per floor: the team score (the Eq. 1 reward summed over the team), packages
collected and trash cleaned, so far and in the running episode; the paper's average
reward (the trainer's avg_reward: each robot's cumulative reward over an episode,
averaged over the robot-episodes that ended). The results table has a row per finished
episode per floor; its summary gives means with Student's t interval
(report/stats.py) once a floor has two episodes.

The engine draws nothing; the dashboard and `ism-lab render` draw its `snapshots()`.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ism_lab.errors import UserError
from ism_lab.files import atomic_write_text, json_ready
from ism_lab.report.stats import mean_ci
from ism_lab.theatre.players import Player
from ism_lab.theatre.recording import Recorder, received_isms, save_recording

MAX_FLOORS = 4
EXPORT_FORMAT = "ism-lab-arena/1"
COUNTS = ("team_score", "packages", "trash", "robots_shot", "trash_touched")
# the env's per-robot event arrays, by the name the scoreboard gives their sums
EVENT_KEYS = {
    "packages": "packages",
    "trash": "trash_cleaned",
    "robots_shot": "robots_shot",
    "trash_touched": "trash_touched",
}


def world_differences(a: Player, b: Player) -> list[str]:
    """World settings in which two trained players differ (occlusion is a floor's own,
    and the team size the arena's)."""
    wa, wb = a.cfg.world.model_dump(mode="json"), b.cfg.world.model_dump(mode="json")
    for w in (wa, wb):
        w["sensing"].pop("occlusion")
        w.pop("n_robots")
    out = []

    def walk(x, y, prefix):
        for k in sorted(set(x) | set(y)):
            if isinstance(x.get(k), dict) and isinstance(y.get(k), dict):
                walk(x[k], y[k], f"{prefix}{k}.")
            elif x.get(k) != y.get(k):
                out.append(f"world.{prefix}{k} ({x.get(k)!r} for {a.name}, {y.get(k)!r} for {b.name})")

    walk(wa, wb, "")
    return out


def _labels(players: list[Player]) -> list[str]:
    """The players' names; a name used twice gets (2), (3)."""
    seen: dict[str, int] = {}
    out = []
    for p in players:
        seen[p.name] = seen.get(p.name, 0) + 1
        out.append(p.name if seen[p.name] == 1 else f"{p.name} ({seen[p.name]})")
    return out


def derived_seed(seed: int, purpose: int) -> int:
    return int(np.random.SeedSequence([int(seed), purpose]).generate_state(1)[0])


class Floor:
    """One policy's floor: its player, its world and what it has scored."""

    def __init__(self, label: str, player: Player, env):
        self.label, self.player, self.env = label, player, env
        self.obs = env.reset()
        self.totals = dict.fromkeys(COUNTS, 0.0)
        self.episodes: list[dict] = []
        self.robot_episode_rewards: list[float] = []
        self.last_reward = np.zeros(env.n_robots, np.float32)

    def step(self) -> bool:
        """One decision; True when the floor's episode ended with it."""
        self.obs, rew, done, info = self.env.step(self.player.act(self.obs, self.env.links))
        self.last_reward = rew[0]
        self.totals["team_score"] += float(np.sum(rew[0], dtype=np.float64))
        for name, key in EVENT_KEYS.items():
            self.totals[name] += float(np.sum(info[key][0], dtype=np.float64))
        if done[0]:
            ep = info["episodes"]
            reward = np.asarray(ep["reward"], np.float64)
            self.robot_episode_rewards += reward.tolist()
            self.episodes.append(
                {
                    "floor": self.label,
                    "episode": len(self.episodes) + 1,
                    "decisions": int(ep["length"][0]),
                    "team_score": _r(reward.sum()),
                    "packages": _r(np.sum(ep["packages"])),
                    "trash": _r(np.sum(ep["trash_cleaned"])),
                    "robots_shot": _r(np.sum(ep["robots_shot"])),
                    "trash_touched": _r(np.sum(ep["trash_touched"])),
                    "avg_reward": _r(reward.mean()),
                    "n_robots": int(reward.size),
                }
            )
        return bool(done[0])

    def score(self) -> dict:
        """The floor's line of the scoreboard."""
        st = self.env.world.robots.stats
        ep_reward = st["reward"][0]
        n = len(self.robot_episode_rewards)
        return {
            "floor": self.label,
            "policy": self.player.name,
            "mode": self.env.mode,
            "n_robots": int(self.env.n_robots),
            "trained_robots": int(self.player.cfg.world.n_robots) if self.player.kind == "trained" else None,
            "episode": len(self.episodes) + 1,
            "episode_decision": int(self.env.world.t[0]),
            **{k: _r(v) for k, v in self.totals.items()},
            "episode_team_score": _r(ep_reward.sum()),
            "episode_packages": _r(st["packages"][0].sum()),
            "episode_trash": _r(st["trash_cleaned"][0].sum()),
            "episode_avg_reward": _r(ep_reward.mean()) if ep_reward.size else None,
            "avg_reward": _r(sum(self.robot_episode_rewards) / n) if n else None,
            "episodes_finished": len(self.episodes),
        }


def _r(v) -> float:
    """Eq. 1 rewards are multiples of 0.2 summed in float32 by the env: 4 decimals hold
    every digit that means something, and the same sums print the same."""
    return round(float(v), 4)


class Arena:
    def __init__(
        self,
        players: list[Player],
        *,
        layout: str | None = None,
        n_robots: int | None = None,
        seed: int = 0,
        respawn_seed: int | None = None,
        confidence: float = 0.95,
    ):
        """Floors for 1 to 4 players (the dashboard asks for 2 to 4; `ism-lab render`
        films one the same way). Every check is made and every floor built before the
        arena holds any of them."""
        if not 1 <= len(players) <= MAX_FLOORS:
            raise UserError(f"an arena has 1 to {MAX_FLOORS} floors, got {len(players)} policies")
        trained = [p for p in players if p.kind == "trained"]
        ref = trained[0] if trained else players[0]
        for p in trained[1:]:
            diffs = world_differences(ref, p)
            if diffs:
                raise UserError(
                    f"{ref.name} and {p.name} cannot share a world: they differ in "
                    f"{'; '.join(diffs[:4])}{' and more' if len(diffs) > 4 else ''}"
                )
        if layout is None:
            layouts = {p.layout for p in trained} or {ref.layout}
            if len(layouts) > 1:
                raise UserError(
                    "the policies were trained on different layouts ("
                    + ", ".join(f"{p.name}: {p.layout}" for p in trained)
                    + "): choose the arena's layout"
                )
            layout = layouts.pop()
        self.layout = layout
        self.seed = int(seed)
        self.respawn_seed = derived_seed(seed, 0x52455350) if respawn_seed is None else int(respawn_seed)
        self.action_seed = derived_seed(seed, 0x41435453)
        self.n_robots = int(n_robots or ref.cfg.world.n_robots)
        self.confidence = confidence
        labels = _labels(players)
        floors = []
        for label, p in zip(labels, players):
            player = p.on_world(ref.cfg).fresh(self.action_seed)
            env = player.make_env(layout=layout, n_robots=self.n_robots, seed=self.seed, respawn_seed=self.respawn_seed)
            floors.append(Floor(label, player, env))
        self.floors = floors
        self.world_cfg = ref.cfg.world
        self.decisions = 0
        self.recorders: list[Recorder] | None = None

    @property
    def labels(self) -> list[str]:
        return [f.label for f in self.floors]

    # ----- playing ------------------------------------------------------------------------
    def step(self) -> list[bool]:
        """Every floor one decision; per floor, whether its episode ended (they end
        together: the same episode length on every floor)."""
        ended = [f.step() for f in self.floors]
        self.decisions += 1
        if self.recorders is not None:
            for f, rec in zip(self.floors, self.recorders):
                rec.add(f.env, 0, f.last_reward)
        return ended

    def run(self, decisions: int) -> None:
        for _ in range(int(decisions)):
            self.step()

    def set_team_size(self, n: int) -> None:
        """A new team on every floor, alike (checked on all first); the running episode
        is dropped and a new one starts everywhere."""
        from ism_lab.world.robots import check_team_size

        check_team_size(int(n))
        for f in self.floors:
            f.env.comm.check_team(int(n))
        for f in self.floors:
            f.obs = f.env.set_team_size(int(n))
            f.last_reward = np.zeros(int(n), np.float32)
        self.n_robots = int(n)

    def snapshots(self) -> list[dict]:
        """Each floor's SPEC-9 snapshot, with `isms`: the ISM its robots received (N, L,
        d, d) or None where they act on none (recording.received_isms)."""
        out = []
        for f in self.floors:
            snap = f.env.snapshot(0)
            isms = received_isms(f.env, 0)
            snap["isms"] = None if isms is None else np.array(isms, np.float32)
            out.append(snap)
        return out

    # ----- recording ----------------------------------------------------------------------
    def start_recording(self) -> None:
        """Record every floor from now on (the state now is the first frame)."""
        self.recorders = [Recorder(f.label, policy=f.player.describe()) for f in self.floors]
        for f, rec in zip(self.floors, self.recorders):
            rec.add(f.env, 0)

    def save_recording(self, path: str | Path, watched=()) -> Path:
        """Save what was recorded since `start_recording` (recording goes on); refused
        inside any of the `watched` folders."""
        if self.recorders is None:
            raise UserError("the arena is not recording: start a recording first")
        return save_recording(path, self.recorders, watched)

    def stop_recording(self) -> None:
        self.recorders = None

    # ----- numbers ------------------------------------------------------------------------
    def scoreboard(self) -> list[dict]:
        return [
            {**f.score(), "decisions": self.decisions, "episode_length": self.world_cfg.episode_length}
            for f in self.floors
        ]

    def results(self) -> list[dict]:
        """One row per finished episode per floor, floor by floor."""
        return [row for f in self.floors for row in f.episodes]

    def summary(self) -> list[dict]:
        """Per floor: episodes, and the mean of each number over them, with an interval
        once there are two or more (None before)."""
        out = []
        for f in self.floors:
            row = {"floor": f.label, "policy": f.player.name, "episodes": len(f.episodes)}
            for key in ("avg_reward", "team_score", "packages", "trash"):
                values = [e[key] for e in f.episodes]
                est = mean_ci(values, confidence=self.confidence)
                row[key] = _r(est.value) if values else None
                several = len(values) >= 2
                row[f"{key}_low"] = _r(est.low) if several else None
                row[f"{key}_high"] = _r(est.high) if several else None
            out.append(row)
        return out

    def describe(self) -> dict:
        return {
            "layout": self.layout,
            "n_robots": self.n_robots,
            "seed": self.seed,
            "respawn_seed": self.respawn_seed,
            "action_seed": self.action_seed,
            "decisions": self.decisions,
            "episode_length": self.world_cfg.episode_length,
            "confidence": self.confidence,
            "floors": [{"floor": f.label, **f.player.describe(), "mode": f.env.mode} for f in self.floors],
        }

    def export(self, folder: str | Path, stem: str = "arena", watched=()) -> tuple[Path, Path]:
        """The arena's numbers as JSON and Markdown in `folder` (written atomically):
        (json_path, md_path). Refused inside any of the `watched` folders."""
        from ism_lab.theatre.catalog import ensure_outside

        folder = Path(folder)
        ensure_outside(folder, watched)
        data = {
            "format": EXPORT_FORMAT,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            **self.describe(),
            "world": self.world_cfg.model_dump(mode="json"),
            "scoreboard": self.scoreboard(),
            "summary": self.summary(),
            "results": self.results(),
        }
        json_path, md_path = folder / f"{stem}.json", folder / f"{stem}.md"
        atomic_write_text(json_path, json.dumps(json_ready(data), indent=1) + "\n")
        atomic_write_text(md_path, arena_markdown(data))
        return json_path, md_path


def _cell(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def _with_interval(row: dict, key: str) -> str:
    if row[key] is None:
        return "–"
    if row[f"{key}_low"] is None:
        return _cell(row[key])
    return f"{_cell(row[key])} [{_cell(row[key + '_low'])}, {_cell(row[key + '_high'])}]"


# Why the arena's numbers are not the Runs tab's (said wherever both are shown)
SCORES_DIFFER = (
    "A policy's score in the Runs tab (its sweep's evaluation: reward per robot per episode of the "
    "evaluation's length, with the run's team) and its final average reward (training: per "
    "robot-episode of its training world) come from other episodes than the arena's, of another "
    "length and team, so the three numbers differ; compare like with like."
)


def team_note(board: list[dict]) -> str:
    """A sentence when the arena's team is not the one its policies trained with (""
    otherwise): a policy playing another team size than it learned with is a different
    test, and is said so."""
    if not board:
        return ""
    n = board[0]["n_robots"]
    other = [
        f"{r['floor']} trained with {r['trained_robots']}"
        for r in board
        if r.get("trained_robots") is not None and r["trained_robots"] != n
    ]
    if not other:
        return ""
    return (
        f"Every floor plays {n} robots; {', '.join(other)} (Robots per floor, in the Runs tab, sets the arena's team)."
    )


def arena_markdown(data: dict) -> str:
    pct = round(100 * data["confidence"])
    lines = [
        f"# Arena: {', '.join(f['floor'] for f in data['floors'])}",
        "",
        f"Layout {data['layout']}, {data['n_robots']} robots, seed {data['seed']} (respawns "
        f"{data['respawn_seed']}), {data['decisions']} decisions of episodes of {data['episode_length']}; "
        f"every floor the same world. Written {data['created']}.",
        "",
        *([team_note(data["scoreboard"]), ""] if team_note(data["scoreboard"]) else []),
        "| floor | policy | mode | actions | path |",
        "| --- | --- | --- | --- | --- |",
    ]
    for f in data["floors"]:
        lines.append(f"| {f['floor']} | {f['kind']} | {f['mode']} | {f['actions']} | {f['path'] or '–'} |")
    finished = sum(r["episodes"] for r in data["summary"])
    lines += [
        "",
        f"## Summary: the mean over each floor's finished episodes ({finished} in all), with its "
        f"[{pct}% t interval] once the floor has two or more",
        "",
        "| floor | episodes | average reward | team score | packages | trash |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for s in data["summary"]:
        lines.append(
            f"| {s['floor']} | {s['episodes']} | {_with_interval(s, 'avg_reward')} | "
            f"{_with_interval(s, 'team_score')} | {_with_interval(s, 'packages')} | "
            f"{_with_interval(s, 'trash')} |"
        )
    lines += [
        "",
        "## So far",
        "",
        "| floor | episode | team score | packages | trash | average reward |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for s in data["scoreboard"]:
        lines.append(
            f"| {s['floor']} | {s['episode']} ({s['episode_decision']} decisions in) | "
            f"{_cell(s['team_score'], 1)} | {_cell(s['packages'], 0)} | {_cell(s['trash'], 0)} | "
            f"{_cell(s['avg_reward'])} |"
        )
    lines += [
        "",
        "## Episodes",
        "",
        "| floor | episode | team score | packages | trash | robots shot | trash touched | average reward |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in data["results"]:
        lines.append(
            f"| {r['floor']} | {r['episode']} | {_cell(r['team_score'], 1)} | {_cell(r['packages'], 0)} | "
            f"{_cell(r['trash'], 0)} | {_cell(r['robots_shot'], 0)} | {_cell(r['trash_touched'], 0)} | "
            f"{_cell(r['avg_reward'])} |"
        )
    lines += [
        "",
        f"Every number here is of this arena's episodes, {data['episode_length']} decisions each. "
        "Average reward: each robot's cumulative Eq. 1 reward over an episode, averaged over the "
        "robot-episodes (the training curve's unit). Team score: the reward summed over the team.",
        "",
        SCORES_DIFFER,
        "",
    ]
    return "\n".join(lines)
