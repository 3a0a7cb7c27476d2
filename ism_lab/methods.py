"""The methods (config key `mode`), as data: what each robot observes, what only the critic
reads, whether teammates exchange learned messages, and whether the network model `comm`
touches it. The env builds observations from this table, the trainer builds networks from
it, reports and the dashboard take their names from it. docs/BASELINES.md says why.

    local    the local observation only (Local-MARL)
    global   + ISM-Global, read by the whole network (the hub sees the full state)
    shared   + ISM-Shared, read by the whole network (paper Algorithm 1, over `comm`)
    mappo    + ISM-Global, read only by the critic: centralised training, decentralised
             execution (the policy, and the ONNX export, see the local observation alone)
    commnet  the local observation; each robot sends a learned message every decision and
             reads the mean of its teammates' messages that reach it (CommNet), over `comm`
"""

from __future__ import annotations

from dataclasses import dataclass

from ism_lab.errors import UserError


@dataclass(frozen=True)
class Method:
    name: str  # the config value (`mode: mappo`)
    label: str  # how tables, figures and the dashboard name it
    ism: str | None  # the matrix appended to every robot's observation: "global", "shared" or None
    actor_reads_ism: bool  # the policy reads that matrix (False: only the critic does)
    messages: bool  # teammates exchange learned messages every decision
    radio: bool  # what the robots get depends on the network model `comm`
    colour: str  # in every plot: the dashboard's charts and exports, the report's figures


METHODS = {
    m.name: m
    for m in (
        # (the colours are matplotlib's first of "tab10", as the committed figures have them)
        Method("local", "Local-MARL", ism=None, actor_reads_ism=False, messages=False, radio=False, colour="#1f77b4"),
        Method(
            "global", "ISM-Global", ism="global", actor_reads_ism=True, messages=False, radio=False, colour="#ff7f0e"
        ),
        Method(
            "shared", "ISM-Shared", ism="shared", actor_reads_ism=True, messages=False, radio=True, colour="#2ca02c"
        ),
        Method("mappo", "MAPPO", ism="global", actor_reads_ism=False, messages=False, radio=False, colour="#9467bd"),
        Method("commnet", "CommNet", ism=None, actor_reads_ism=False, messages=True, radio=True, colour="#8c564b"),
    )
}
MODES = tuple(METHODS)
MODE_CHOICES = " | ".join(MODES)  # what a --mode help says: every method, in the table's order


def on_the_radio(mode: str) -> bool:
    """Whether what a method's robots get depends on the network model `comm` (ISM-Shared,
    CommNet), so that a run's `comm` settings say something about it; an unknown mode: no."""
    return mode in METHODS and METHODS[mode].radio


def method(name: str) -> Method:
    """The method called `name`; an unknown one gets the list."""
    if name not in METHODS:
        raise UserError(f"unknown mode {name!r}; use one of: {', '.join(MODES)}")
    return METHODS[name]
