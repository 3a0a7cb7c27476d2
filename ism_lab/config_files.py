"""Reading the YAML files of `static_configs/` (experiments, layouts, sweeps, the
dashboard) with messages that name the file and the field.

The bottom of the data layer: `ism_lab.config` (the models) and `ism_lab.layouts`
(walls as data) both read their files through it, and `config` checks an experiment's
layout through `layouts`, so the two import in one direction only.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import BaseModel, ValidationError

from ism_lab.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent
STATIC_CONFIGS = REPO_ROOT / "static_configs"


def format_validation_error(exc: ValidationError, source: str) -> str:
    lines = [f"invalid configuration in {source}:"]
    for err in exc.errors():
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        lines.append(f"  {field}: {msg} (got {err.get('input')!r})" if err["type"] != "extra_forbidden"
                     else f"  {field}: {msg}")
    return "\n".join(lines)


def read_yaml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys, got {type(data).__name__}")
    return data


def validate_section(model: type[BaseModel], data: dict, source: str):
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None
