"""The hub of ISM-Shared over a real network: uploads that are lost or late, robots that go
silent, broadcasts that do not arrive (config section `comm`).

The paper's ISM-Shared (Algorithm 1, `ism_lab.ism.ism_shared`) assumes a perfect network:
every decision every robot uploads its position and what it observes, and every robot
gets the matrix back. Here each decision:

1. every online robot makes an upload: its pose, and the packages and trash it observes
   (which item, and where it saw it). The upload is lost with probability `drop`, and
   otherwise reaches the hub `delay` decisions later. Offline robots make none.
2. the hub keeps the newest upload that has reached it from each robot, and its age;
   an upload older than `max_age` decisions is forgotten.
3. the hub builds the matrix from what it holds. Robots layer: each held upload's robot
   position. Items (Algorithm 1's dedup: an item counts once, however many robots report
   it): an item counts at the place of its newest report, unless an upload newer than
   that report covered that place with its sensing square and did not see the item there
   (the newer upload wins for what it saw: the item was taken since, or has moved).
4. the hub sends the matrix back; each online robot gets it with probability
   1 - `broadcast_drop`, and otherwise acts on the last matrix it got (all zeros before
   the first). Offline robots keep the last matrix they got.

With the default perfect network this is exactly Algorithm 1; the environment then skips
the hub and computes the matrix directly (`ism_lab.ism.count_layers`), the same numbers.
The hub runs across episodes, as a real one would: it does not see the simulator put the
robots back at an episode's start, so until their next uploads arrive it holds where they
were. Only ISM-Shared goes through the hub: ISM-Global's camera and Local need no radio.
Everything is batched over the worlds of a `BatchEnv` (E worlds x N robots x K items).
"""

from __future__ import annotations

import numpy as np

from ism_lab.config import CommConfig, ISMConfig
from ism_lab.ism.matrix import count_layers, ism_cell


class Hub:
    def __init__(
        self,
        comm: CommConfig,
        ism_cfg: ISMConfig,
        floor: float,
        sensing: float,
        n_envs: int,
        n_robots: int,
        n_packages: int,
        n_trash: int,
        seed: int = 0,
    ):
        comm.check_team(n_robots)
        self.comm, self.ism_cfg, self.floor, self.sensing = comm, ism_cfg, floor, sensing
        self.rng = np.random.default_rng(seed)
        E, N = n_envs, n_robots
        self.E, self.N = E, N
        self.online = np.ones((E, N), dtype=bool)
        self.online[:, comm.offline] = False
        S = comm.delay + 1  # uploads in flight: one slot per decision
        self.clock = 0
        self.flight = {"valid": np.zeros((S, E, N), dtype=bool), "pose": np.zeros((S, E, N, 3))}
        self.held = {"time": np.full((E, N), -1, dtype=np.int64), "pose": np.zeros((E, N, 3))}
        self.valid = np.zeros((E, N), dtype=bool)  # the held uploads the hub still believes
        self.kinds = {"packages": n_packages, "trash": n_trash}
        for kind, K in self.kinds.items():
            self.flight[f"seen_{kind}"] = np.zeros((S, E, N, K), dtype=bool)
            self.flight[f"where_{kind}"] = np.zeros((S, E, K, 2))
            self.held[f"seen_{kind}"] = np.zeros((E, N, K), dtype=bool)
            self.held[f"where_{kind}"] = np.zeros((E, N, K, 2))
        L, d = len(ism_cfg.layers), ism_cfg.grid
        self.matrix = np.zeros((E, L, d, d), dtype=np.float32)  # what the hub holds
        self.received = np.zeros((E, N, L, d, d), dtype=np.float32)  # what each robot acts on

    # ----- one decision ------------------------------------------------------------------
    def tick(
        self,
        robots: np.ndarray,
        headings: np.ndarray,
        seen: dict,
        where: dict,
        sent: np.ndarray | None = None,
        got: np.ndarray | None = None,
    ) -> np.ndarray:
        """Uploads of this decision in, matrices out. robots (E, N, 2), headings (E, N);
        seen[kind] (E, N, K): robot n observes item k now; where[kind] (E, K, 2): the items'
        positions now. Which uploads get through (`sent`) and which robots get the matrix
        back (`got`), both (E, N) bool, are drawn from the network model unless given.
        Returns what every robot acts on, (E, N, L, d, d)."""
        c, comm = self.clock, self.comm
        E, N = self.E, self.N
        f, h = self.flight, self.held
        S = comm.delay + 1
        # 1. this decision's uploads go out
        w = c % S
        if sent is None:
            sent = self.rng.random((E, N)) >= comm.drop if comm.drop > 0 else np.ones((E, N), dtype=bool)
        sent = sent & self.online
        f["valid"][w] = sent
        f["pose"][w, ..., :2], f["pose"][w, ..., 2] = robots, headings
        for kind in self.kinds:
            f[f"seen_{kind}"][w] = seen[kind]
            f[f"where_{kind}"][w] = where[kind]
        # 2. the ones made `delay` decisions ago arrive (with delay 0: these same ones)
        r = (c - comm.delay) % S
        arrive = f["valid"][r] & (c >= comm.delay)
        if arrive.any():
            h["time"][arrive] = c - comm.delay
            np.copyto(h["pose"], f["pose"][r], where=arrive[..., None])
            for kind in self.kinds:
                np.copyto(h[f"seen_{kind}"], f[f"seen_{kind}"][r], where=arrive[..., None])
                np.copyto(h[f"where_{kind}"], f[f"where_{kind}"][r][:, None], where=arrive[..., None, None])
        # 3. what the hub still believes, and the matrix it makes of it
        valid = h["time"] >= 0
        if comm.max_age is not None:
            valid &= c - h["time"] <= comm.max_age
        self.matrix = self._matrix(valid)
        # 4. the broadcast back
        if got is None:
            got = self.rng.random((E, N)) >= comm.broadcast_drop if comm.broadcast_drop > 0 else np.ones((E, N), bool)
        got = got & self.online
        np.copyto(self.received, self.matrix[:, None], where=got[..., None, None, None])
        self.valid = valid
        self.clock += 1
        return self.received

    def _matrix(self, valid: np.ndarray) -> np.ndarray:
        h = self.held
        layers = {"robots": (h["pose"][..., :2], valid)}
        for kind in self.kinds:
            layers[kind] = self._items(valid, h[f"seen_{kind}"], h[f"where_{kind}"])
        return count_layers([layers[name] for name in self.ism_cfg.layers], self.E, self.floor, self.ism_cfg.grid)

    def _items(self, valid, seen, where):
        """Each item's place (E, K, 2) and whether it counts (E, K), by the rule in the
        module docstring."""
        E, N, K = seen.shape
        if K == 0:
            return np.zeros((E, 0, 2)), np.zeros((E, 0), dtype=bool)
        t = self.held["time"]
        reported = seen & valid[..., None]
        when = np.where(reported, t[..., None], -1)  # (E, N, K)
        newest = when.argmax(axis=1)  # robot with the newest report
        t_report = np.take_along_axis(when, newest[:, None, :], axis=1)[:, 0]  # (E, K), -1: none
        place = np.take_along_axis(where, newest[:, None, :, None], axis=1)[:, 0]  # (E, K, 2)
        # a newer upload that looked at that place and did not see the item there
        pose = self.held["pose"]
        dx = place[:, None, :, 0] - pose[..., None, 0]
        dy = place[:, None, :, 1] - pose[..., None, 1]
        c, s = np.cos(pose[..., 2])[..., None], np.sin(pose[..., 2])[..., None]
        half = self.sensing / 2
        looked = (np.abs(dx * c + dy * s) < half) & (np.abs(-dx * s + dy * c) < half)
        newer = valid[..., None] & (t[..., None] > t_report[:, None, :])
        gone = (looked & newer & ~seen).any(axis=1)
        return place, (t_report >= 0) & ~gone

    # ----- for the dashboard -------------------------------------------------------------
    def ages(self, e: int = 0) -> np.ndarray:
        """Age in decisions of the newest upload the hub holds that covered each ISM cell
        of world e (d, d); inf where no upload it holds looked. Coverage: the cell holds
        one of the points of a 10 x 10 grid over the upload's sensing square."""
        d = self.ism_cfg.grid
        out = np.full((d, d), np.inf)
        valid = self.valid[e]
        if not valid.any():
            return out
        g = (np.arange(10) + 0.5) / 10 * self.sensing - self.sensing / 2
        gx, gy = [a.ravel() for a in np.meshgrid(g, g, indexing="ij")]
        pose = self.held["pose"][e][valid]
        age = (self.clock - 1 - self.held["time"][e][valid]).astype(float)
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
        px = pose[:, :1] + gx * c - gy * s
        py = pose[:, 1:2] + gx * s + gy * c
        cells = ism_cell(np.stack([px, py], axis=-1), self.floor, d)  # (robots, 100, 2)
        flat = cells[..., 0] * d + cells[..., 1]
        best = np.full(d * d, np.inf)
        np.minimum.at(best, flat.ravel(), np.repeat(age, flat.shape[1]))
        return best.reshape(d, d)
