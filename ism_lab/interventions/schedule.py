"""A schedule: the changes of a run, each at a step, as a YAML file (docs/COMMAND_LINE.md).

    - step: 0
      change: {kind: place, object: package, x: 10, y: -5}
    - step: 200000
      change: {kind: team_size, value: 6}
    - step: 400000
      change: {kind: comm, drop: 0.3}
    - step: 0                   # a change repeated at a rate: steps 0, 20480, ... below 1 M
      every: 20480
      until: 1000000
      change: {kind: help_idle}

A change at step S lands at the first update boundary at or past S, before that
update's rollout (`changes.py`). Entries run in step order (a tie keeps the file's
order). The whole file is checked before anything runs (`check`), change after change
against the run as it will be there: a bad entry is one message naming its line, and
nothing changes. `ism-lab train --schedule` runs one headless; `ism-lab schedule
--from-run` writes the one a dashboard session made, from its events.jsonl.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ism_lab.errors import ConfigError, UserError
from ism_lab.files import atomic_write_text
from ism_lab.interventions.changes import KINDS, Change, Setting, change_from_event

SCHEDULE_FILE = "schedule.yaml"  # the copy a run folder keeps of the schedule it ran


class Entry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    step: int = Field(ge=0, description="the agent step at (or after) which the change lands")
    change: Change


MAX_REPEATS = 10_000  # a repeated entry's changes at the most (a typo in `every` is not a million changes)


class Repeated(BaseModel):
    """An entry repeated at a rate: its change at `step`, `step + every`, ... below `until`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    step: int = Field(ge=0, description="the first agent step it lands at (or after)")
    every: int = Field(ge=1, description="agent steps between two of its changes")
    until: int = Field(ge=1, description="no change at or after this agent step")
    change: Change

    def entries(self) -> list[Entry]:
        if self.until <= self.step:
            raise ValueError(f"until ({self.until:,}) must come after step ({self.step:,})")
        steps = range(self.step, self.until, self.every)
        if len(steps) > MAX_REPEATS:
            raise ValueError(
                f"every {self.every:,} from {self.step:,} until {self.until:,} makes {len(steps):,} "
                f"changes, more than {MAX_REPEATS:,}"
            )
        return [Entry(step=n, change=self.change) for n in steps]


@dataclass
class Schedule:
    entries: list[Entry] = field(default_factory=list)
    source: str = "schedule"  # the file's name in messages
    lines: list[int] = field(default_factory=list)  # each entry's line in the file (0: unknown)

    def __post_init__(self) -> None:
        order = sorted(range(len(self.entries)), key=lambda i: self.entries[i].step)  # stable: ties keep their order
        lines = self.lines or [0] * len(self.entries)
        self.entries = [self.entries[i] for i in order]
        self.lines = [lines[i] for i in order]

    def __len__(self) -> int:
        return len(self.entries)

    def where(self, i: int) -> str:
        line = self.lines[i] if i < len(self.lines) else 0
        return f"{self.source}:{line}: entry {i}" if line else f"{self.source}: entry {i}"

    def check(self, cfg, start: int = 0) -> None:
        """Every change from entry `start` on against the run as it will be where it lands:
        `cfg` (an ExperimentConfig) is the run where entry `start` lands; the budget is its
        ppo.max_steps."""
        s = Setting.of(cfg)
        budget = cfg.ppo.max_steps
        for i, entry in enumerate(self.entries):
            if i < start:
                continue
            if entry.step >= budget:
                raise UserError(
                    f"{self.where(i)}: step {entry.step:,} is past the run's budget of {budget:,} steps "
                    "(ppo.max_steps; --steps): the change would never land"
                )
            try:
                entry.change.check(s)
            except UserError as exc:
                raise UserError(f"{self.where(i)}: {entry.change.kind} at step {entry.step:,}: {exc}") from None
            s = entry.change.after(s)

    def to_yaml(self) -> str:
        # a comm change's event also lists the fields it names ("changed"): the file does not
        data = [
            {"step": e.step, "change": {k: v for k, v in e.change.event().items() if k != "changed"}}
            for e in self.entries
        ]
        return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)

    def write(self, path: Path) -> None:
        atomic_write_text(Path(path), self.to_yaml())

    def labels(self) -> list[str]:
        """`step: what` for each entry (the Runs tab, train.log)."""
        return [f"{e.step:,}: {e.change.label()}" for e in self.entries]


def load_schedule(path: str | Path) -> Schedule:
    """A schedule file, validated; a ConfigError naming the line of the first problem."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"schedule file not found: {path}")
    return parse_schedule(path.read_text(), str(path))


def parse_schedule(text: str, source: str = "schedule") -> Schedule:
    try:
        root = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source} is not valid YAML: {exc}") from None
    if data is None:
        data = []
    if not isinstance(data, list):
        raise ConfigError(
            f"{source}: a schedule is a list of entries (- step: N\\n  change: {{kind: ...}}), "
            f"got a {type(data).__name__}"
        )
    entries, lines = [], []
    for i, item in enumerate(data):
        node = root.value[i] if root is not None else None
        line = node.start_mark.line + 1 if node is not None else 0
        try:
            made = (
                Repeated.model_validate(item).entries()
                if isinstance(item, dict) and "every" in item
                else [Entry.model_validate(item)]
            )
        except ValidationError as exc:
            raise ConfigError(_message(exc, source, i, node, line)) from None
        except ValueError as exc:  # a repeat that makes no change, or too many
            raise ConfigError(f"{source}:{line}: entry {i}: {exc}") from None
        entries += made
        lines += [line] * len(made)
    return Schedule(entries, source, lines)


def _message(exc: ValidationError, source: str, i: int, node, line: int) -> str:
    """The first of pydantic's errors, at the line of the key it is about."""
    err = exc.errors()[0]
    loc = [str(p) for p in err["loc"]]
    if err["type"] == "union_tag_invalid":
        tag = err.get("ctx", {}).get("tag")
        what = f"unknown change {tag!r}; the changes are: {', '.join(KINDS)}"
        loc = ["change", "kind"]
    elif err["type"] == "union_tag_not_found":
        what = f"a change names its kind (kind: one of {', '.join(KINDS)})"
    elif err["type"] == "extra_forbidden":
        what = f"unknown key {loc[-1]!r}"
    elif err["type"] == "missing":
        what = f"{loc[-1]!r} is missing"
    else:
        what = err["msg"].removeprefix("Value error, ")
        if "input" in err and not isinstance(err["input"], dict):
            what += f" (got {err['input']!r})"
    # the kind's name sits in the loc of a tagged union (change, <kind>, field): drop it
    keys = [k for k in loc if k not in KINDS]
    line = _line_of(node, keys) or line
    where = f"{source}:{line}" if line else source
    return f"{where}: entry {i}, {'.'.join(keys) or 'the entry'}: {what}"


def _line_of(node, keys: list[str]) -> int:
    """The line of the deepest key of `keys` that the YAML node holds (0: none)."""
    line = 0
    for key in keys:
        if not isinstance(node, yaml.MappingNode):
            break
        for k, v in node.value:
            if k.value == key:
                line, node = k.start_mark.line + 1, v
                break
        else:
            break
    return line


def schedule_lines(events: list[dict], most: int = 12) -> list[str]:
    """The changes a run's events.jsonl records, one `step: what` line each (the step they
    landed at), for the Runs tab; at most `most` lines and one that says how many more. A
    line that is no change the lab knows is left out (the folder is the user's)."""
    lines = []
    for event in events:
        try:
            change = change_from_event(event)
        except ValueError:
            continue
        if change is not None:
            lines.append(f"{int(event.get('step', 0)):,}: {change.label()}")
    if len(lines) > most:
        lines = lines[:most] + [f"... and {len(lines) - most} more (events.jsonl)"]
    return lines


def schedule_from_events(events: list[dict], source: str = "events.jsonl") -> Schedule:
    """The changes a run's events.jsonl records, as the schedule that makes them again
    (each at the step it was scheduled at, or landed at)."""
    entries = []
    for event in events:
        change = change_from_event(event)
        if change is not None:
            entries.append(Entry(step=int(event.get("scheduled", event.get("step", 0))), change=change))
    return Schedule(entries, source)
