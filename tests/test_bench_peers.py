"""`ism-lab bench env --peer vmas`: VMAS's discovery scenario measured in the same run
as our simulator, both figures and their ratio printed; without the optional extra,
one message naming the pip command. (Figures are printed, never asserted.)"""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
BENCH = ["bench", "env", "--peer", "vmas", "--modes", "local", "--envs", "8", "--procs", "1", "--seconds", "0.3"]


def run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=600)


@pytest.mark.skipif(importlib.util.find_spec("vmas") is None, reason='needs the peers extra: pip install -e ".[peers]"')
def test_peer_vmas_is_measured_beside_ours_with_the_ratio():
    # the JSON lines, then the table, from one interpreter (VMAS and torch imported once)
    r = run(
        f"import sys; from ism_lab.cli import main; rc = main({BENCH + ['--json']!r}); print('-' * 8, flush=True); "
        f"sys.exit(rc or main({BENCH!r}))"
    )
    assert r.returncode == 0, r.stderr
    json_part, text = r.stdout.split("-" * 8 + "\n")
    ours, peer = [json.loads(line) for line in json_part.splitlines()]
    assert ours["mode"] == "local" and ours["n_envs"] == 8 and ours["agent_steps_per_s"] > 0
    assert peer["peer"] == "vmas" and peer["scenario"] == "discovery" and peer["version"]
    assert (peer["n_envs"], peer["n_agents"], peer["procs"]) == (8, 4, 1) and peer["agent_steps_per_s"] > 0
    assert peer["ours_over_peer"]["local"] == pytest.approx(
        ours["agent_steps_per_s"] / peer["agent_steps_per_s"], rel=0.01
    )
    assert "agent decisions/s" in text and "VMAS" in text and "ours / vmas: local " in text


def test_without_the_extra_the_flag_names_the_pip_command(monkeypatch, capsys):
    # vmas made unimportable in this process, as in an install without the extra (the
    # check is the command's own, before anything starts: no interpreter of its own needed)
    from ism_lab.cli import main

    monkeypatch.setitem(sys.modules, "vmas", None)
    rc = main(BENCH)
    out, err = capsys.readouterr()
    assert rc == 2 and "Traceback" not in err, err
    assert 'needs VMAS, an optional extra: pip install -e ".[peers]"' in err
    assert out == ""  # refused before anything was measured
