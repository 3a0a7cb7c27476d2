"""Files in and out, for every layer: YAML read with messages that name the file and the
field (experiments, layouts, sweeps, the dashboard, a run's config.yaml), whole-file
writes that are atomic (temp file in the same folder, fsync, os.replace, fsync of the
folder: a crash or Ctrl+C never leaves half a file), and the one rule for numbers in
JSON and CSV (`json_value`: NaN and Inf are missing).

The bottom of the data layer: `ism_lab.config` (the models) and `ism_lab.layouts`
(walls as data) both read their files through it, and `config` checks an experiment's
layout through `layouts`, so the two import in one direction only.
"""

from __future__ import annotations

import io
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from ism_lab.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent


def _static_configs() -> Path:
    """Where the shipped experiments, layouts and reference numbers are, found once: an
    installed package carries them as `ism_lab/static_configs/` (setup.py maps the
    repository's top-level folder there); a checkout (or an editable install) keeps them
    at the top of the repository."""
    packaged = Path(__file__).resolve().parent / "static_configs"
    return packaged if packaged.is_dir() else REPO_ROOT / "static_configs"


STATIC_CONFIGS = _static_configs()
# A checkout: the folder that holds static_configs/ and ism_lab/ side by side (paths in
# the dashboard's file and the names in reports are relative to it). An installed
# package has none: its static_configs/ lives inside the package.
CHECKOUT = REPO_ROOT if STATIC_CONFIGS == REPO_ROOT / "static_configs" else None
SHIPPED_ROOT = STATIC_CONFIGS.parent  # `static_configs/...` names are relative to this


def shipped_path(path: str | Path) -> Path:
    """A relative `static_configs/...` path (as configs and docs write them) to the
    shipped file, wherever the package lives; any other path unchanged."""
    path = Path(path)
    if not path.is_absolute() and path.parts[:1] == ("static_configs",) and not path.exists():
        return SHIPPED_ROOT / path
    return path


def format_validation_error(exc: ValidationError, source: str) -> str:
    lines = [f"invalid configuration in {source}:"]
    for err in exc.errors():
        field = ".".join(str(p) for p in err["loc"]) or "(top level)"
        if err["type"] == "extra_forbidden":
            lines.append(f"  {field}: unknown key")
            continue
        # our own checks of a section say what they found; pydantic's prefix adds nothing
        msg = err["msg"].removeprefix("Value error, ")
        got = repr(err.get("input"))
        # a section's check gets the whole section as its input: name it only when short
        lines.append(f"  {field}: {msg} (got {got})" if len(got) <= 120 else f"  {field}: {msg}")
    return "\n".join(lines)


def read_yaml(path: str | Path) -> dict:
    path = shipped_path(path)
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


# ----------------------------------------------------------------------------- atomic files


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def current_umask() -> int:
    """The process's umask (reading it means setting it; it is set straight back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _file_mode() -> int:
    """The mode open() would give a new file (mkstemp's own 0600 would hide runs from others)."""
    return 0o666 & ~current_umask()


def free_name(folder: Path, base: str) -> str:
    """`base`, or `base-2`, `base-3`, ... : the first that does not exist in `folder`."""
    name, k = base, 1
    while (Path(folder) / name).exists():
        k += 1
        name = f"{base}-{k}"
    return name


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_torch_save(path: Path, obj: Any) -> None:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


# ----------------------------------------------------------------------------- JSON and CSV values


def json_value(value: Any) -> Any:
    """JSON/CSV value: NaN and Inf become None (empty cell), numpy scalars plain floats."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def finite_number(value: Any) -> float | None:
    """`value` read as a finite float, or None (missing, not a number, NaN or infinite):
    the same rule read back as `json_value` writes."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def json_ready(obj: Any) -> Any:
    """A nested dict / list with every value through `json_value` (keys as strings)."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    return json_value(obj)
