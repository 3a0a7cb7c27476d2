"""Does this network fit these observations? One home for the check that a checkpoint
to resume, a policy to evaluate and a policy to play each make before they run (each
names the problem in its own words)."""

from __future__ import annotations

SIZE = "size"  # the network reads observations of another length
LAYOUT = "layout"  # a network that reads the observation's images was built for another layout


def observation_misfit(spec: dict, obs_dim: int, obs_layout: dict | None = None) -> str | None:
    """SIZE, LAYOUT or None (it fits) for a network of `spec` (`net.spec()`, or a
    checkpoint's) and observations of `obs_dim` laid out as `obs_layout` (None: the
    layout is not checked). An mlp reads the vector whole: only its length matters."""
    if spec.get("obs_dim") != obs_dim:
        return SIZE
    layout = spec.get("layout")
    if obs_layout is not None and layout is not None and spec.get("encoder", "mlp") != "mlp" and layout != obs_layout:
        return LAYOUT
    return None
