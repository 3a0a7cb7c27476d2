"""`ism-lab reproduce --ray-address` with an address no Ray head answers at: one message
naming the address, in seconds (ray.init alone retries such an address for a quarter of
an hour), and the output folder untouched. No cluster is needed: every address here is
malformed, or on this machine's loopback interface, or a name the resolver refuses
without asking a DNS server."""

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ism_lab.bench.headless_browser import free_port
from ism_lab.cli import main

REPO = Path(__file__).resolve().parent.parent
# longer than the 253 characters a DNS name may have: the resolver refuses it at once
UNRESOLVABLE = ".".join(["a" * 60] * 5)


def folder_state(folder: Path) -> dict:
    return {p.relative_to(folder): (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    "address, needle",
    [
        ("39:6395", "bad --ray-address '39:6395': 39 is neither a host name nor an IPv4 address"),
        ("10.0.5:6379", "10.0.5 is neither a host name nor an IPv4 address"),
        ("headnode", "bad --ray-address 'headnode': no port"),
        ("headnode:", "bad --ray-address 'headnode:': no port"),
        ("headnode:63 79", "the port '63 79' is not a number"),
        ("headnode:http", "the port 'http' is not a number"),
        ("headnode:70000", "the port 70000 is not between 1 and 65535"),
        (":6379", "no host"),
        ("fd00::5:6379", "an IPv6 address goes in brackets"),
        pytest.param(
            f"{UNRESOLVABLE}:6379",
            f"cannot reach a Ray cluster at {UNRESOLVABLE}:6379: the host {UNRESOLVABLE} does not resolve",
            id="a host that does not resolve",
        ),
        ("[::1]:1", "cannot reach a Ray cluster at [::1]:1: nothing answers there"),
        ("ray://127.0.0.1:1", "cannot reach a Ray cluster at ray://127.0.0.1:1: nothing answers there"),
    ],
)
def test_an_address_that_is_wrong_is_one_message_naming_it(address, needle, tmp_path, capsys):
    t0 = time.monotonic()
    assert main(["reproduce", "--quick", "--ray-address", address, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "ray start --head" in err
    assert time.monotonic() - t0 < 10
    assert not (tmp_path / "out").exists()


def test_reproduce_at_a_port_where_nothing_listens_says_so_at_once(tmp_path):
    """As a user runs it: a new output folder is not made, an existing one (a sweep's
    results) is left as it was."""
    address = f"127.0.0.1:{free_port()}"
    existing = tmp_path / "results"
    (existing / "runs").mkdir(parents=True)
    (existing / "sweep.json").write_text('{"invocations": []}\n')
    (existing / "runs" / "note.txt").write_text("a result\n")
    before = folder_state(existing)
    for out in (tmp_path / "new", existing):
        t0 = time.monotonic()
        res = subprocess.run(
            [sys.executable, "-m", "ism_lab", "reproduce", "--quick", "--ray-address", address, "--out", str(out)],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )
        took = time.monotonic() - t0
        assert res.returncode == 2, res.stdout + res.stderr
        assert res.stderr.strip() == (
            f"ism-lab reproduce: error: cannot reach a Ray cluster at {address}: nothing answers there "
            "(connection refused); start the head with `ray start --head` and pass the address it prints, and "
            "check that its port is open from this machine"
        ), res.stderr
        assert took < 60 and "Traceback" not in res.stdout + res.stderr
    assert not (tmp_path / "new").exists()
    assert folder_state(existing) == before and sorted(p.name for p in existing.iterdir()) == ["runs", "sweep.json"]


@pytest.fixture
def own_home(tmp_path, monkeypatch):
    """A HOME of the test's own and no token in the environment: what Ray finds here is
    what the test put there, whatever ran before it (a local Ray start writes
    ~/.ray/auth_token) and whatever the user's home holds."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    for name in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH", "RAY_AUTH_MODE"):
        monkeypatch.delenv(name, raising=False)
    return home


@pytest.mark.slow
@pytest.mark.parametrize("token", [False, True], ids=["no token here", "a token in ~/.ray"])
def test_a_port_that_answers_but_is_no_ray_head_is_given_up_on_in_half_a_minute(
    token, own_home, tmp_path, capsys, monkeypatch
):
    """A port that takes connections and never replies (a firewall's, another program's):
    ray.init waits 40 s per try there, twenty times. (The head's answer is waited for
    GCS_TIMEOUT_S, 25 s; 8 here, which is as much of a no-answer and keeps the suite quick.)

    On a machine that never ran Ray there is no token either: the lab says first that no
    Ray head is there (a token would not help until one is), and then that a token is
    missing too; with a token (a machine where Ray ran) only the first."""
    from ism_lab.sweep import cluster

    monkeypatch.setattr(cluster, "GCS_TIMEOUT_S", 8.0)
    if token:
        (own_home / ".ray").mkdir()
        (own_home / ".ray" / "auth_token").write_text("0123456789abcdef" * 4)
    with socket.create_server(("127.0.0.1", 0)) as server:
        accepted = []
        threading.Thread(target=lambda: [accepted.append(server.accept()) for _ in iter(int, 1)], daemon=True).start()
        address = f"127.0.0.1:{server.getsockname()[1]}"
        t0 = time.monotonic()
        assert main(["reproduce", "--quick", "--ray-address", address, "--out", str(tmp_path / "out")]) == 2
        took = time.monotonic() - t0
    err = capsys.readouterr().err.strip()
    assert f"cannot reach a Ray cluster at {address}: something answers there, but no Ray head replied" in err, err
    assert ("this machine also has no Ray token" in err) is not token, err
    assert len(err.splitlines()) == 1 and took < 40
    assert not (tmp_path / "out").exists()
    # nothing was written into the home, the token (if any) left as it was
    assert sorted(p.relative_to(own_home).as_posix() for p in own_home.rglob("*")) == (
        [".ray", ".ray/auth_token"] if token else []
    )
