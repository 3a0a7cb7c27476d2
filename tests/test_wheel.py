"""The lab as a package: the wheel carries the code, the shipped experiments and layouts
(the repository's top-level static_configs/, mapped into the package by setup.py) and the
`ism-lab` command, and an installed lab runs from any folder; its declared dependencies
cover what it imports.

What each test proves, and what it costs on 2 cores:
- `test_the_declared_dependencies_cover_every_import` (a second): every third-party module
  the package imports outside its optional extras comes from a distribution that
  pyproject.toml's dependencies pull in (directly or through theirs), so a fresh
  `pip install ism_lab` has it.
- `test_the_wheel_installed_elsewhere_trains_from_a_far_folder` (slow, ~40 s): the wheel is
  built from the repository, installed (not editable) into a new venv, and from a
  temporary folder `ism-lab --version` answers, `ism-lab train` trains a few updates with
  the shipped default experiment, and a layout the user keeps in their own folder is
  found through ISM_LAB_LAYOUTS. The venv sees this venv's packages
  (through a .pth file): a full install of the dependencies (torch, ray, onnxruntime,
  tensorboard ... 1.8 GB) takes about 5 minutes here, beyond the suite's budget; the first
  test proves the dependencies instead, and the test checks that the installed
  distribution's own requirements hold in that venv. docs/PACKAGE.md has the full fresh
  install, measured.
"""

import ast
import importlib.metadata as md
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from packaging.requirements import Requirement

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "ism_lab"
# imported only where an optional extra is installed (pyproject's optional-dependencies),
# each behind a guard or in a module of that extra alone
OPTIONAL = {"benchmarl", "torchrl", "tensordict", "vmas", "wandb", "mlflow", "playwright", "websockets"}


def _top_level_imports() -> set[str]:
    found = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - {"ism_lab", "__future__"}


def _closure(requirements: list[str]) -> set[str]:
    """The distributions (normalised names) that `requirements` pull in, in this venv."""
    seen: set[str] = set()
    todo = [Requirement(r) for r in requirements]
    while todo:
        req = todo.pop()
        if req.marker is not None and not req.marker.evaluate({"extra": ""}):
            continue
        name = req.name.lower().replace("_", "-")
        if name in seen:
            continue
        seen.add(name)
        for extra in req.extras:  # ray[default]: the extra's own requirements too
            todo += [
                Requirement(r)
                for r in md.requires(name) or []
                if Requirement(r).marker is not None and Requirement(r).marker.evaluate({"extra": extra})
            ]
        todo += [Requirement(r) for r in md.requires(name) or []]
    return seen


def _declared() -> list[str]:
    import tomllib

    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]


def test_the_declared_dependencies_cover_every_import():
    provided = _closure(_declared())
    by_module = md.packages_distributions()
    missing = {}
    for module in sorted(_top_level_imports() - OPTIONAL):
        dists = {d.lower().replace("_", "-") for d in by_module.get(module, [])}
        if not dists & provided:
            missing[module] = sorted(dists) or "no installed distribution"
    assert not missing, f"imported but not among pyproject's dependencies (or theirs): {missing}"


def _run(cmd, **kw):
    res = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert res.returncode == 0, f"{cmd} failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.mark.slow
def test_the_wheel_installed_elsewhere_trains_from_a_far_folder(tmp_path):
    dist = tmp_path / "dist"
    # the build backend of this venv (no isolated build env to download); the wheel from the
    # repository as `python -m build` makes it (docs/PACKAGE.md)
    _run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(REPO)])
    (wheel,) = dist.glob("ism_lab-*.whl")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)])
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    ours = Path(sysconfig.get_paths()["purelib"])
    assert site != ours
    # this venv's packages (torch, ray, ...) visible there, after its own: a path line in a
    # .pth file (the .pth files in that folder are not run, so the editable install of
    # this checkout, which one of them starts, stays out)
    (site / "test_venv_packages.pth").write_text(f"{ours}\n")
    # --no-deps: pip would take this venv's ism_lab (editable) for the wheel's; the
    # requirements of the installed wheel are checked below instead
    _run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall", str(wheel)])

    far = tmp_path / "elsewhere"
    (far / "my_layouts").mkdir(parents=True)
    (far / "my_layouts" / "corridor.yaml").write_text(
        "name: corridor\nwalls:\n  - [[-20, -50], [-20, 30]]\n  - [[20, 50], [20, -30]]\n"
    )
    env = {**os.environ, "ISM_LAB_LAYOUTS": str(far / "my_layouts")}
    env.pop("PYTHONPATH", None)
    where = _run(
        [
            str(py),
            "-c",
            "import ism_lab, ism_lab.files as f, importlib.metadata as md; "
            "print(ism_lab.__file__); print(f.STATIC_CONFIGS); print(f.CHECKOUT); "
            "print('\\n'.join(md.requires('ism_lab')))",
        ],
        cwd=far,
        env=env,
    ).stdout.splitlines()
    assert Path(where[0]).is_relative_to(site) and Path(where[1]) == site / "ism_lab" / "static_configs"
    assert where[2] == "None"  # not a checkout: nothing read from the repository
    shipped = {p.relative_to(REPO / "static_configs") for p in (REPO / "static_configs").rglob("*.yaml")}
    assert {p.relative_to(Path(where[1])) for p in Path(where[1]).rglob("*.yaml")} == shipped

    # the installed distribution's own requirements hold in that venv
    check = (
        "import importlib.metadata as md, sys\nfrom packaging.requirements import Requirement\n"
        "bad = []\nfor r in map(Requirement, md.requires('ism_lab')):\n"
        "    if r.marker is not None and not r.marker.evaluate({'extra': ''}): continue\n"
        "    try: v = md.version(r.name)\n    except md.PackageNotFoundError: bad.append(str(r)); continue\n"
        "    if not r.specifier.contains(v, prereleases=True): bad.append(f'{r} (has {v})')\n"
        "sys.exit('\\n'.join(bad) or None)\n"
    )
    _run([str(py), "-c", check], cwd=far, env=env)

    cli = venv / "bin" / "ism-lab"
    version = _run([str(cli), "--version"], cwd=far, env=env).stdout.strip()
    assert version == f"ism-lab {md.version('ism_lab')}"
    small = [
        "--set",
        "ppo.buffer_size=256",
        "--set",
        "ppo.batch_size=128",
        "--set",
        "ppo.time_horizon=32",
        "--set",
        "ppo.torch_threads=1",
        "--set",
        "ppo.n_envs=2",
        "--set",
        "ppo.summary_freq=256",
    ]
    _run(
        [str(cli), "train", "--steps", "512", "--layout", "corridor", "--run-dir", "runs/a", *small],
        cwd=far,
        env=env,
        timeout=300,
    )
    run = far / "runs" / "a"
    assert (run / "policy.pt").is_file() and (run / "summary.json").is_file()
    assert "layout: corridor" in (run / "config.yaml").read_text()
    assert len((run / "metrics.csv").read_text().splitlines()) >= 3  # a header and two updates or more
