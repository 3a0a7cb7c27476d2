"""Where each update's batch of experience comes from (`ppo.pipeline`).

    SyncPipeline    collect in this process, then learn: the ML-Agents loop, one core
    AsyncPipeline   a collector process (this module, run as a program) steps the worlds
                    and acts while this process learns: two cores, and every buffer but
                    the first after a start is one update behind (`Batch.lag`)

The trainer asks either for `next_batch(version)` once per update; `version` counts the
updates its network has made, so `Batch.lag` is how many updates the weights that
collected the batch are behind the ones it is learned with (metrics.csv's policy_lag).

The async protocol is strict turn-taking over one socket. The learner writes the current
weights into shared memory and asks for a buffer in slot s; the collector copies them
into its own network, fills slot s and answers. Right after the answer the learner asks
for slot 1-s (with the weights it has then) and learns from slot s while the collector
fills 1-s. Each side touches shared memory only while the other waits for it, so there
are no locks, and which weights collect which buffer is fixed by this order, never by
timing: a seed gives the same run every time. The collector has its own torch generator
(seeded from the run's seed and step count), the learner's draws only minibatches.

What lives where: the collector process holds the training worlds; the learner keeps a
one-world copy (`env`) for the shapes, the observation layout and the settings the
dashboard shows, and applies every live change of the config to both. An edit of the
worlds (a placement, removal, respawn: `edit`) goes to the collector's worlds alone.

Dying together. The collector ends when the learner's end of the socket closes (EOF at
its next read or write) and, on Linux, at once when the process that started it dies,
kill -9 included (PR_SET_PDEATHSIG). It ignores SIGINT: a terminal's Ctrl+C reaches the
whole process group, and the learner, which saves the checkpoint, ends the collector.
The collector holds nothing that a checkpoint keeps (a resume starts fresh worlds, as a
sync run does), so ending it is always safe.
"""

from __future__ import annotations

import math
import mmap
import os
import signal
import socket
import subprocess
import sys
import tempfile
import traceback
import weakref
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING
from multiprocessing.connection import Connection
from multiprocessing.reduction import recv_handle, send_handle

import torch

from ism_lab.rl.memory import keep_freed_memory
from ism_lab.rl.networks import MultiCategorical, Policy
from ism_lab.rl.rollout import Collector, EpisodeLog, Rollout

if TYPE_CHECKING:
    from ism_lab.env.batch import BatchEnv

STOP_WAIT_S = 5.0  # a collector told to go gets this long before SIGKILL
# the collector's program: SIGINT ignored before anything else (a Ctrl+C in the terminal
# reaches the whole process group; the learner ends the collector itself)
CHILD_MAIN = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
    "from ism_lab.rl.pipeline import main; sys.exit(main(sys.argv[1:]))"
)
ROLLOUT_FIELDS = ("obs", "actions", "logprobs", "values", "rewards", "dones", "links")


@dataclass
class Batch:
    buf: Rollout  # valid until the next `next_batch`
    log: EpisodeLog  # the robot-episodes that ended while it was collected
    lag: int  # updates between the weights that collected it and the learner's
    clock: int  # the worlds' clock (decisions since the run began) at its end


def make_env(cfg, n_envs: int, seed: int, clock: int = 0):
    """The batch of worlds a run trains in (the trainer's `make_env`, which tests replace),
    at `clock` decisions: a resumed run's worlds and a rebuilt team's go on at the time of
    the worlds they replace, so a changing layout is where it would have been
    (docs/WORLD.md). Their episodes start afresh, as a new batch's do."""
    from ism_lab.env import BatchEnv

    env = BatchEnv(
        cfg.world,
        cfg.ism,
        layout=cfg.layout,
        mode=cfg.mode,
        n_envs=n_envs,
        n_robots=cfg.world.n_robots,
        seed=seed,
        comm=cfg.comm,
    )
    if clock:
        env.set_clock(clock)
    return env


def allocate_rollout(pc, n_envs: int, n_robots: int, obs_dim: int, branches: int, team: bool, device) -> Rollout:
    """One buffer: n_envs x n_robots agents x time_horizon steps (a team network keeps the links)."""
    return Rollout.allocate(
        pc.time_horizon, n_envs * n_robots, obs_dim, branches, device, team=(n_envs, n_robots) if team else None
    )


def edit_worlds(env, change, collector: Collector | None = None):
    """A change's edit of running worlds (a placement, removal, respawn); the collector acts
    next on what the robots see after it. Returns the change's `Landed` (or None)."""
    landed = change.edit(env)
    if landed is not None and collector is not None:
        collector.replace_obs(env.observe())
    return landed


def retarget(env, cfg, collector: Collector | None = None) -> None:
    """A new network or occlusion on running worlds: their episodes go on, and the
    collector acts next on the observation the change gives."""
    if cfg.world.sensing.occlusion != env.world_cfg.sensing.occlusion:
        obs = env.set_occlusion(cfg.world.sensing.occlusion)
        if collector is not None:
            collector.replace_obs(obs)
    if cfg.comm != env.comm:
        obs = env.set_comm(cfg.comm)
        if collector is not None:
            collector.replace_obs(obs)


# ----------------------------------------------------------------------------- sync


class SyncPipeline:
    """Collection in this process, between two updates."""

    def __init__(self, env, net, value_norm, pc, device, build_env) -> None:
        self.net, self.value_norm, self.pc, self.device = net, value_norm, pc, device
        self._build_env = build_env
        self._attach(env)

    def _attach(self, env) -> None:
        self.env = env
        self.collector = Collector(env, self.net, self.value_norm, self.pc.gamma, self.device)
        self.dist = self.collector.dist
        self.buf = allocate_rollout(
            self.pc, env.n_envs, env.n_robots, int(env.obs_dim), len(env.action_nvec), self.net.team, self.device
        )

    def next_batch(self, version: int) -> Batch:
        self.collector.log = EpisodeLog()
        self.collector.collect(self.buf)
        return Batch(self.buf, self.collector.log, 0, self.env.clock)

    def drop_in_flight(self) -> None:
        pass  # nothing is collected between two updates

    def retarget(self, cfg) -> None:
        retarget(self.env, cfg, self.collector)

    def edit(self, change):
        """A change's edit of the training worlds (`interventions/changes.py`); its `Landed`."""
        return edit_worlds(self.env, change, self.collector)

    def rebuild(self, cfg, n_envs: int, seed: int, clock: int) -> None:
        del self.env, self.collector, self.buf  # drop the old worlds before building the new
        self._attach(self._build_env(cfg, n_envs, seed, clock))

    def set_threads(self, n: int) -> None:
        torch.set_num_threads(max(1, int(n)))

    @property
    def collector_pid(self) -> int | None:
        return None

    def close(self) -> None:
        pass


# ----------------------------------------------------------------------------- shared memory


def _layout(weights: dict, pc, n_envs: int, n_robots: int, obs_dim: int, branches: int, team: bool) -> list:
    """(name, dtype, shape) of everything the two processes share: the network's
    weights and two rollout slots. Both sides build their tensors from this list."""
    out = [(f"w.{k}", str(v.dtype).removeprefix("torch."), tuple(v.shape)) for k, v in weights.items()]
    probe = allocate_rollout(pc, 1, n_robots, 1, 1, team, "cpu")  # only for the dtypes
    T, A = pc.time_horizon, n_envs * n_robots
    shapes = {
        "obs": (T, A, obs_dim),
        "actions": (T, A, branches),
        "logprobs": (T, A),
        "values": (T, A),
        "rewards": (T, A),
        "dones": (T, A),
        "links": (T, n_envs, n_robots, n_robots),
    }
    for s in (0, 1):
        for name in ROLLOUT_FIELDS:
            t = getattr(probe, name)
            if t is not None:
                out.append((f"{s}.{name}", str(t.dtype).removeprefix("torch."), shapes[name]))
    return out


class SharedTensors:
    """Named tensors in one block of shared memory: an anonymous file (memfd on Linux, an
    unlinked temporary file elsewhere) that disappears with the last process that maps
    it, however they end. `fd` given: map the block another process made."""

    ALIGN = 64

    def __init__(self, layout: list, fd: int | None = None) -> None:
        offsets, size = [], 0
        for _name, dtype, shape in layout:
            offsets.append(size)
            nbytes = math.prod(shape) * torch.empty((), dtype=getattr(torch, dtype)).element_size()
            size += -(-max(nbytes, 1) // self.ALIGN) * self.ALIGN
        if fd is None:
            fd = _anonymous_file(size)
        self.fd, self.size = fd, size
        self._map = mmap.mmap(fd, size)
        self.tensors = {}
        for (name, dtype, shape), off in zip(layout, offsets):
            n = math.prod(shape)
            self.tensors[name] = (
                torch.frombuffer(self._map, dtype=getattr(torch, dtype), count=n, offset=off).view(shape)
                if n
                else torch.empty(shape)
            )

    def rollout(self, slot: int) -> Rollout:
        t = {k: self.tensors[f"{slot}.{k}"] for k in ROLLOUT_FIELDS if f"{slot}.{k}" in self.tensors}
        return Rollout(
            obs=t["obs"],
            actions=t["actions"],
            logprobs=t["logprobs"],
            values=t["values"],
            rewards=t["rewards"],
            dones=t["dones"],
            links=t.get("links"),  # a team network's alone
        )

    def weights(self) -> dict:
        return {k[2:]: v for k, v in self.tensors.items() if k.startswith("w.")}


def _anonymous_file(size: int) -> int:
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("ism-lab-rollouts")
    else:
        f = tempfile.TemporaryFile()
        fd = os.dup(f.fileno())
        f.close()
    os.ftruncate(fd, size)
    return fd


# ----------------------------------------------------------------------------- async, learner side


class CollectorFailed(RuntimeError):
    """The collector process raised or died: training cannot go on (the last periodic
    checkpoint stays the resume point)."""


class AsyncPipeline:
    """The learner's handle of its collector process."""

    def __init__(
        self, cfg, n_envs: int, env_seed: int, rng_seed: int, net, value_norm, env, device, build_env, clock: int
    ) -> None:
        """`env`: this process's one-world copy of the training worlds (built with
        `build_env(cfg, 1, env_seed, clock)`); the collector builds the `n_envs` worlds that
        train, at `clock` decisions."""
        self.net, self.value_norm, self.device, self._build_env = net, value_norm, device, build_env
        self.env = env
        self.dist = MultiCategorical(env.action_nvec, device=device)
        self.threads = torch.get_num_threads()
        self.pending: tuple[int, int] | None = None  # (slot, weights version) being collected
        self.collected: dict | None = None  # its answer, when it came in early (`worlds`)
        self.slot = 0
        self.collector_threads: int | None = None
        ours, theirs = socket.socketpair()
        self.process = subprocess.Popen(
            [sys.executable, "-c", CHILD_MAIN, str(theirs.fileno()), str(os.getpid())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
        )
        theirs.close()
        self.conn = Connection(ours.detach())
        self._closed = weakref.finalize(self, _end, self.process, self.conn)
        self._setup(cfg, n_envs, env_seed, rng_seed, clock)

    @property
    def collector_pid(self) -> int:
        return self.process.pid

    def _setup(self, cfg, n_envs: int, env_seed: int, rng_seed: int | None, clock: int) -> None:
        """Give the collector its worlds and a fresh block of shared memory (at the start,
        and after a new team or layout, when the buffers change shape)."""
        env, team = self.env, bool(self.net.team)
        weights = self.net.state_dict()
        layout = _layout(weights, cfg.ppo, n_envs, cfg.world.n_robots, int(env.obs_dim), len(env.action_nvec), team)
        self.shared = SharedTensors(layout)
        self.slots = [self.shared.rollout(0), self.shared.rollout(1)]
        self.learn_buf: Rollout | None
        if self.device.type != "cpu":  # the update runs where the network is; collection on the CPU
            self.learn_buf = allocate_rollout(
                cfg.ppo, n_envs, cfg.world.n_robots, int(env.obs_dim), len(env.action_nvec), team, self.device
            )
        else:
            self.learn_buf = None
        self._send(
            (
                "setup",
                {
                    "config": cfg.model_dump(mode="json"),
                    "n_envs": n_envs,
                    "env_seed": env_seed,
                    "clock": clock,
                    "rng_seed": rng_seed,
                    "layout": layout,
                    "threads": self.threads,
                },
            )
        )
        send_handle(self.conn, self.shared.fd, self.process.pid)
        self._expect("ready")
        os.close(self.shared.fd)  # both processes map it now; it goes with the last mapping

    def _send(self, msg) -> None:
        try:
            self.conn.send(msg)
        except OSError as exc:
            raise CollectorFailed(f"the collector process is gone ({exc}){self._exit_note()}") from None

    def _expect(self, kind: str) -> dict:
        try:
            got, payload = self.conn.recv()
        except (EOFError, OSError):
            raise CollectorFailed(f"the collector process ended unexpectedly{self._exit_note()}") from None
        if got == "error":
            raise CollectorFailed(f"the collector process failed:\n{payload}")
        assert got == kind, (got, kind)
        return payload

    def _exit_note(self) -> str:
        try:
            code = self.process.wait(1.0)
        except subprocess.TimeoutExpired:
            return ""
        return f" (exit status {code})"

    def _request(self, version: int) -> tuple[int, int]:
        """Collect the next buffer with the weights as they are now, in the free slot."""
        with torch.no_grad():
            for k, v in self.net.state_dict().items():
                self.shared.tensors[f"w.{k}"].copy_(v)
        norm = {k: float(v) for k, v in self.value_norm.state_dict().items()}
        self._send(("collect", {"slot": self.slot, "value_norm": norm, "threads": self.threads}))
        self.pending = (self.slot, version)
        self.slot = 1 - self.slot
        return self.pending

    def next_batch(self, version: int) -> Batch:
        # None: the first, or the first after a live change: no overlap
        slot, used = self.pending if self.pending is not None else self._request(version)
        reply = self._take_collected()
        self.pending = None
        self._request(version)  # the next one is collected while this one is learned
        buf = self.slots[slot]
        buf.next_value = torch.from_numpy(reply["next_value"])
        buf.finite = reply["finite"]
        self.collector_threads = reply["threads"]
        if self.learn_buf is not None:
            for k in ROLLOUT_FIELDS:
                if getattr(buf, k) is not None:
                    getattr(self.learn_buf, k).copy_(getattr(buf, k))
            self.learn_buf.next_value = buf.next_value.to(self.device)
            self.learn_buf.finite = buf.finite
            buf = self.learn_buf
        return Batch(buf, reply["log"], version - used, reply["clock"])

    def drop_in_flight(self) -> None:
        """Wait for the buffer being collected and throw it away (its worlds are about to
        change, so the next update learns only from what follows the change)."""
        if self.pending is not None:
            self._take_collected()
            self.pending = None

    def _take_collected(self) -> dict:
        reply, self.collected = self.collected or self._expect("collected"), None
        return reply

    def worlds(self) -> dict:
        """What the collector's training worlds run with (team, layout, network,
        occlusion), asked between two updates without disturbing the run: a buffer in
        flight is kept for the next update."""
        if self.pending is not None and self.collected is None:
            self.collected = self._expect("collected")
        self._send(("describe", {}))
        return self._expect("described")

    def retarget(self, cfg) -> None:
        retarget(self.env, cfg)
        self.drop_in_flight()
        self._send(("retarget", {"config": cfg.model_dump(mode="json")}))
        self._expect("done")

    def edit(self, change):
        """A change's edit of the collector's training worlds; the buffer in flight, collected
        before it, is dropped. Its `Landed` (None for a change that edits no world)."""
        from ism_lab.env.batch_edits import Landed

        if not change.edits_worlds():  # nothing to send: a change of the config alone
            return None
        self.drop_in_flight()
        self._send(("edit", {"change": change.model_dump(mode="json", exclude_unset=True)}))
        landed = self._expect("edited")
        return None if landed is None else Landed(**landed)

    def rebuild(self, cfg, n_envs: int, seed: int, clock: int) -> None:
        self.drop_in_flight()
        del self.env, self.shared, self.slots  # drop the old worlds and buffers before building the new
        self.env = self._build_env(cfg, 1, seed, clock)
        self.dist = MultiCategorical(self.env.action_nvec, device=self.device)
        self._setup(cfg, n_envs, seed, None, clock)

    def set_threads(self, n: int) -> None:
        """Torch threads of each side (the collector takes them with its next buffer)."""
        self.threads = max(1, int(n))
        torch.set_num_threads(self.threads)

    def close(self) -> None:
        self._closed()


def _end(process: subprocess.Popen, conn: Connection) -> None:
    """End the collector now: it holds nothing a checkpoint keeps."""
    conn.close()
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


# ----------------------------------------------------------------------------- async, collector side


class CollectorSide:
    """The collector process's state: the training worlds, a copy of the network, the
    value normalisation it acts with, and its view of the shared memory."""

    def __init__(self) -> None:
        self.net: Policy | None = None
        self.collector: Collector | None = None
        self.shared: SharedTensors | None = None
        self.env: BatchEnv | None = None

    def _ready(self) -> tuple[Collector, SharedTensors, BatchEnv]:
        """The collector, the shared memory and the worlds, which `setup` (always the
        learner's first message) made."""
        assert self.collector is not None and self.shared is not None and self.env is not None, "setup comes first"
        return self.collector, self.shared, self.env

    def setup(self, args: dict, fd: int) -> None:
        from ism_lab.config import ExperimentConfig
        from ism_lab.rl.networks import make_network
        from ism_lab.rl.normalise import IdentityNorm, RunningMeanStd

        cfg = ExperimentConfig.model_validate(args["config"])
        self.cfg = cfg
        self.collector = self.env = None  # the old worlds go first
        self.env = env = make_env(cfg, args["n_envs"], args["env_seed"], args["clock"])
        if self.net is None:  # the network outlives a rebuild
            torch.set_num_threads(max(1, int(args["threads"])))
            self.net = make_network(cfg.ppo, env.obs_layout, env.action_nvec, cfg.mode)
            self.params = self.net.state_dict()  # views of the parameters
            self.value_norm = RunningMeanStd() if cfg.ppo.normalize_value else IdentityNorm()
            torch.manual_seed(args["rng_seed"])  # the actions' generator
        self.collector = Collector(env, self.net, self.value_norm, cfg.ppo.gamma, torch.device("cpu"))
        self.shared = SharedTensors(args["layout"], fd)
        os.close(fd)

    def collect(self, args: dict) -> dict:
        collector, shared, env = self._ready()
        if args["threads"] != torch.get_num_threads():
            torch.set_num_threads(args["threads"])
        with torch.no_grad():
            for k, v in shared.weights().items():
                self.params[k].copy_(v)
        self.value_norm.load_state_dict(
            {k: torch.tensor(v, dtype=torch.float64) for k, v in args["value_norm"].items()}
        )
        buf = shared.rollout(args["slot"])
        collector.log = EpisodeLog()
        collector.collect(buf)
        assert buf.next_value is not None  # collect sets it
        return {
            "next_value": buf.next_value.numpy().copy(),
            "finite": bool(buf.finite),
            "log": collector.log,
            "clock": env.clock,
            "threads": torch.get_num_threads(),
        }

    def describe(self) -> dict:
        env = self._ready()[2]
        return {
            "n_envs": env.n_envs,
            "n_robots": env.n_robots,
            "layout": self.cfg.layout,
            "comm": env.comm.model_dump(mode="json"),
            "occlusion": env.world_cfg.sensing.occlusion,
            "clock": env.clock,
        }

    def edit(self, args: dict) -> dict | None:
        from ism_lab.interventions.changes import parse_change

        collector, _, env = self._ready()
        landed = edit_worlds(env, parse_change(args["change"]), collector)
        return None if landed is None else asdict(landed)

    def retarget(self, args: dict) -> None:
        from ism_lab.config import ExperimentConfig

        self.cfg = ExperimentConfig.model_validate(args["config"])
        retarget(self.env, self.cfg, self.collector)


def _die_with_parent(parent: int) -> None:
    """On Linux, SIGKILL this process the moment its parent ends, however it ends."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # it ended before the line above ran
        os._exit(0)


def serve(conn: Connection) -> None:
    side = CollectorSide()
    while True:
        kind, args = conn.recv()
        if kind == "setup":
            side.setup(args, recv_handle(conn))
            conn.send(("ready", {}))
        elif kind == "collect":
            conn.send(("collected", side.collect(args)))
        elif kind == "retarget":
            side.retarget(args)
            conn.send(("done", {}))
        elif kind == "edit":
            conn.send(("edited", side.edit(args)))
        elif kind == "describe":
            conn.send(("described", side.describe()))
        else:
            raise ValueError(f"unknown collector command {kind!r}")


def main(argv: list[str]) -> int:
    """The collector process (CHILD_MAIN): argv = the socket's fd, the learner's pid."""
    fd, parent = int(argv[0]), int(argv[1])
    _die_with_parent(parent)
    keep_freed_memory()  # as the learner does (ism_lab/rl/memory.py)
    conn = Connection(fd)
    try:
        serve(conn)
    except (EOFError, OSError):
        return 0  # the learner is gone: nothing of ours to keep
    except BaseException:  # noqa: BLE001 - the learner raises it with this text
        try:
            conn.send(("error", traceback.format_exc()))
        except OSError:
            traceback.print_exc()
        return 1
    return 0
