"""The one thing pyproject.toml cannot say: the repository keeps its experiments and
layouts in the top-level `static_configs/` (one copy, where users and docs look for
them), and the wheel carries that folder as the package data `ism_lab/static_configs/`,
where an installed lab finds it (ism_lab/files.py). Everything else is in pyproject.toml."""

from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).parent
# static_configs/ and each folder in it (experiments, layouts, reference) as data-only
# packages under ism_lab.static_configs, so that setuptools carries their YAML files
DATA = [
    "ism_lab.static_configs",
    *(f"ism_lab.static_configs.{d.name}" for d in sorted((HERE / "static_configs").iterdir()) if d.is_dir()),
]

setup(
    packages=[*find_packages(include=["ism_lab", "ism_lab.*"]), *DATA],
    package_dir={"ism_lab.static_configs": "static_configs"},
    package_data={name: ["*.yaml"] for name in DATA},
)
