"""Running mean and variance of the value targets (value normalisation).

Why: the team reward scale (+2 per package, -2 per shot) gives returns from about -50 to
+30, and with the trunk shared between actor and critic an unscaled value loss would
swamp the policy gradient. The critic learns returns in units of their running standard
deviation; GAE and the metrics use real units.
"""

from __future__ import annotations

import torch


class RunningMeanStd:
    """Chan et al.'s parallel merge of batch moments, in float64 (stable over millions)."""

    def __init__(self, epsilon: float = 1e-4):
        self.mean = torch.zeros((), dtype=torch.float64)
        self.var = torch.ones((), dtype=torch.float64)
        self.count = torch.tensor(epsilon, dtype=torch.float64)

    def update(self, x: torch.Tensor) -> None:
        x = x.detach().to(torch.float64).flatten().cpu()
        batch_mean, batch_var, batch_count = x.mean(), x.var(unbiased=False), x.numel()
        delta = batch_mean - self.mean
        total = self.count + batch_count
        self.mean = self.mean + delta * batch_count / total
        m2 = self.var * self.count + batch_var * batch_count + delta**2 * self.count * batch_count / total
        self.var = m2 / total
        self.count = total

    @property
    def std(self) -> torch.Tensor:
        return torch.sqrt(self.var + 1e-8)

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.mean.to(x.device)) / self.std.to(x.device)).to(x.dtype)

    def denormalise(self, x: torch.Tensor) -> torch.Tensor:
        return (x * self.std.to(x.device) + self.mean.to(x.device)).to(x.dtype)

    def state_dict(self) -> dict:
        return {"mean": self.mean.clone(), "var": self.var.clone(), "count": self.count.clone()}

    def load_state_dict(self, state: dict) -> None:
        self.mean = state["mean"].to(torch.float64)
        self.var = state["var"].to(torch.float64)
        self.count = state["count"].to(torch.float64)


class IdentityNorm(RunningMeanStd):
    """Used when value normalisation is off: same interface, no scaling."""

    def update(self, x: torch.Tensor) -> None:
        pass

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        return x

    def denormalise(self, x: torch.Tensor) -> torch.Tensor:
        return x
