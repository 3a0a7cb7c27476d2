"""Where the lab finds its files, in a checkout as in an installed package
(ism_lab/files.py, ism_lab/layouts/; docs/PACKAGE.md): the shipped static_configs/, a
`static_configs/...` path from any folder, and the layouts a user adds without touching
the package (ISM_LAB_LAYOUTS, or static_configs/layouts/ of the current folder)."""

import pytest

from ism_lab import __version__
from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.errors import ConfigError
from ism_lab.files import CHECKOUT, REPO_ROOT, STATIC_CONFIGS, shipped_path
from ism_lab.layouts import LAYOUT_PATH_VAR, available_layouts, layout_folders, load_layout

CORRIDOR = "name: corridor\nwalls:\n  - [[-20, -50], [-20, 30]]\n  - [[20, 50], [20, -30]]\n"


def test_a_checkout_reads_its_top_level_static_configs():
    assert CHECKOUT == REPO_ROOT and STATIC_CONFIGS == REPO_ROOT / "static_configs"
    assert layout_folders()[0] == STATIC_CONFIGS / "layouts"


def test_a_shipped_path_works_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert (
        shipped_path("static_configs/experiments/slow_robots.yaml")
        == STATIC_CONFIGS / "experiments" / "slow_robots.yaml"
    )
    assert load_experiment("static_configs/experiments/slow_robots.yaml").world.max_speed == 5
    # a file of the user's own with that relative path wins: it is what they named
    (tmp_path / "static_configs" / "experiments").mkdir(parents=True)
    (tmp_path / "static_configs" / "experiments" / "slow_robots.yaml").write_text("seed: 7\n")
    assert load_experiment("static_configs/experiments/slow_robots.yaml").seed == 7
    with pytest.raises(ConfigError, match="config file not found: nowhere.yaml"):
        load_experiment("nowhere.yaml")


def test_a_users_layout_is_found_by_name_through_the_search_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "my_layouts"
    mine.mkdir()
    (mine / "corridor.yaml").write_text(CORRIDOR)
    monkeypatch.delenv(LAYOUT_PATH_VAR, raising=False)
    with pytest.raises(ConfigError, match=r"unknown layout 'corridor'.*ISM_LAB_LAYOUTS"):
        load_layout("corridor")
    monkeypatch.setenv(LAYOUT_PATH_VAR, f"{tmp_path / 'missing'}:{mine}")
    assert "corridor" in available_layouts() and {"open", "office"} <= set(available_layouts())
    assert load_layout("corridor").name == "corridor" and len(load_layout("corridor").interior) == 2
    assert load_experiment(None, {"layout": "corridor"}).layout == "corridor"
    # the current folder's static_configs/layouts/ too, and a name in two folders is refused
    (tmp_path / "static_configs" / "layouts").mkdir(parents=True)
    (tmp_path / "static_configs" / "layouts" / "corridor.yaml").write_text(CORRIDOR)
    with pytest.raises(ConfigError, match="layout 'corridor' is in more than one folder"):
        load_layout("corridor")
    (tmp_path / "static_configs" / "layouts" / "open.yaml").write_text(CORRIDOR.replace("corridor", "open"))
    with pytest.raises(ConfigError, match="layout 'open' is in more than one folder"):
        load_layout("open")
    # by its path, a layout file works as it always did
    assert load_layout(mine / "corridor.yaml").name == "corridor"


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"ism-lab {__version__}"
