"""CommNet's messages over the network model of ISM-Shared (config section `comm`,
`ism_lab/ism/hub.py`): which teammates' messages reach each robot, decision by decision.

Each decision every robot computes a message from what it observes (the network's
first layer, `ism_lab/rl/networks.py`) and its next layer reads the mean of the messages of
its teammates that reach it. The messages go the way ISM-Shared's uploads go, through the
hub, which relays to each robot the messages of the others:

* an offline robot sends nothing and hears nothing;
* a message is lost on its way to the hub with probability `drop` (for every teammate);
* the relay to a robot is lost with probability `broadcast_drop`: that robot hears no one
  this decision (it keeps no last mean: a message belongs to the decision it was sent in);
* a late message (`delay` > 0) arrives after the decision it was computed for has been
  acted on; CommNet reads a message only in that decision, so a late message is lost:
  with any delay no robot hears anyone, and each reads zeros;
* `max_age` has nothing to forget: no message is kept past its decision;
* a robot never hears itself; a robot that hears no one (alone in its team, or every
  message lost) reads zeros.

`Relay.tick()` draws this for a decision as `links` (E, N, N) bool: links[e, i, j] is true
when robot j's message reaches robot i in world e. The perfect network (the default) is
every teammate, every decision, and draws nothing.
"""

from __future__ import annotations

import numpy as np

from ism_lab.config import CommConfig


class Relay:
    def __init__(self, comm: CommConfig, n_envs: int, n_robots: int, seed: int = 0):
        comm.check_team(n_robots)
        self.comm, self.E, self.N = comm, n_envs, n_robots
        self.rng = np.random.default_rng(seed)
        self.online = np.ones((n_envs, n_robots), dtype=bool)
        self.online[:, comm.offline] = False
        self.others = ~np.eye(n_robots, dtype=bool)[None].repeat(n_envs, axis=0)  # (E, N, N)

    def tick(self) -> np.ndarray:
        """Who hears whom in this decision: (E, N, N) bool, [e, receiver, sender]."""
        c, E, N = self.comm, self.E, self.N
        if c.perfect:
            return self.others.copy()
        sent = self.online & (self.rng.random((E, N)) >= c.drop if c.drop > 0 else True)
        got = self.online & (self.rng.random((E, N)) >= c.broadcast_drop if c.broadcast_drop > 0 else True)
        if c.delay > 0:
            sent = np.zeros_like(sent)  # every message arrives after its decision: lost
        return self.others & got[:, :, None] & sent[:, None, :]


def unheard(comm: CommConfig) -> str | None:
    """Why no CommNet message could ever be heard over `comm`, or None. Training over such
    a network cannot learn messages (their layer only ever reads zeros), so the trainer
    refuses it; a trained CommNet may still be evaluated there."""
    if comm.delay > 0:
        return (
            f"comm.delay {comm.delay}: a CommNet message is read in the decision it is sent, so a late "
            "one is lost and no robot would ever hear a teammate"
        )
    if comm.drop >= 1:
        return "comm.drop 1: every message would be lost"
    if comm.broadcast_drop >= 1:
        return "comm.broadcast_drop 1: no robot would ever get the relayed messages"
    return None


def relay_notes(comm: CommConfig) -> list[str]:
    """The settings of `comm` that CommNet honours otherwise than ISM-Shared's hub does
    (see the module docstring), one sentence each; empty when there are none."""
    notes = []
    if comm.delay > 0:
        notes.append(
            f"comm.delay {comm.delay}: late messages are lost (a CommNet message belongs to the decision "
            "it was sent in), so no robot hears a teammate"
        )
    if comm.broadcast_drop > 0:
        notes.append(
            f"comm.broadcast_drop {comm.broadcast_drop:g}: a robot that misses the relay hears no one "
            "in that decision (it keeps no last mean, as an ISM-Shared robot keeps its last matrix)"
        )
    if comm.max_age is not None:
        notes.append(f"comm.max_age {comm.max_age}: no effect, CommNet keeps no message past its decision")
    return notes
