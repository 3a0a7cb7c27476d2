"""`ism-lab render`: real .mp4 and .gif files of policies side by side and of a
recording, read back with imageio (frame count, size); bad input refused with one
message before anything is written."""

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import torch

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.env import BatchEnv
from ism_lab.theatre.arena import Arena
from ism_lab.theatre.catalog import scan
from ism_lab.theatre.film import film_states
from ism_lab.drawing.frames import PALETTE, FloorScene, Painter
from ism_lab.theatre.players import load_player
from theatre_fixtures import fingerprint


@pytest.fixture(autouse=True)
def one_thread():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)  # the command sets one thread for itself


def render(capsys, *args) -> tuple[int, str]:
    code = main(["render", *map(str, args)])
    out = capsys.readouterr()
    return code, (out.out + out.err).strip()


def frames_of(path: Path) -> np.ndarray:
    return iio.imread(path, index=None)


def test_two_runs_side_by_side_as_mp4(tmp_path, capsys, theatre_sweep):
    before = fingerprint(theatre_sweep)
    out = tmp_path / "pair.mp4"
    code, text = render(
        capsys,
        "--run",
        theatre_sweep / "runs" / "open_shared_seed0",
        "--compare",
        "greedy",
        "--out",
        out,
        "--decisions",
        12,
        "--ism",
        "--seed",
        3,
    )
    assert code == 0, text
    assert text.startswith(f"wrote {out}: 13 pictures of 2 floor(s) in ")
    video = frames_of(out)
    painter = Painter(
        [FloorScene("a", 100, 1, np.zeros((0, 2, 2))), FloorScene("b", 100, 1, np.zeros((0, 2, 2)))], ism=True
    )
    assert video.shape == (13, painter.height, painter.width, 3)
    assert video.shape[1] % 2 == 0 and video.shape[2] % 2 == 0
    assert not np.array_equal(video[0], video[-1])  # things moved
    assert fingerprint(theatre_sweep) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pair.mp4"]  # no temporary file left


def test_a_gif_keeps_the_painters_colours(tmp_path, capsys):
    out = tmp_path / "greedy.gif"
    code, text = render(
        capsys,
        "--run",
        "greedy",
        "--out",
        out,
        "--decisions",
        5,
        "--layout",
        "office",
        "--robots",
        3,
        "--floor-px",
        200,
        "--fps",
        20,
    )
    assert code == 0, text
    video = frames_of(out)
    assert video.shape[0] == 6 and video.shape[3] == 3
    colours = {tuple(c) for c in np.unique(video.reshape(-1, 3), axis=0)}
    assert colours <= set(PALETTE)


def test_a_recording_films_all_its_floors(tmp_path, capsys, theatre_sweep):
    torch.set_num_threads(1)
    es = {e.name: e for e in scan([theatre_sweep])}
    arena = Arena([load_player(es["open_local_seed0"]), load_player(es["random"])], seed=1)
    arena.start_recording()
    arena.run(8)
    rec = arena.save_recording(tmp_path / "arena.npz")
    code, text = render(capsys, "--recording", rec, "--out", tmp_path / "replay.mp4")
    assert code == 0, text
    assert frames_of(tmp_path / "replay.mp4").shape[0] == 9
    code, text = render(capsys, "--recording", rec, "--out", tmp_path / "start.gif", "--decisions", 3)
    assert code == 0 and frames_of(tmp_path / "start.gif").shape[0] == 4


def test_the_dashboards_function_films_snapshots(tmp_path):
    cfg = load_experiment()
    env = BatchEnv(cfg.world, cfg.ism, layout="simple_walls", mode="global", n_robots=2, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    states = []
    for t in range(4):
        env.step(rng.integers(0, env.action_nvec, size=(1, 2, 4)))
        states.append([{**env.snapshot(0), "caption": f"decision {t}", "ism": env.ism("global")[0]}])
    path = film_states(tmp_path / "live.mp4", [FloorScene.of_env(env, "live")], states, ism=True, floor_px=240)
    assert frames_of(path).shape[0] == 4


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--run", "greedy", "--out", "{tmp}/x.avi"], "unknown video extension '.avi'; use .mp4 or .gif"),
        (["--run", "greedy", "--out", "{tmp}/x"], "unknown video extension '(none)'"),
        (["--run", "greedy", "--out", "{tmp}/x.mp4", "--decisions", "0"], "--decisions must be at least 1 (got 0)"),
        (["--run", "greedy", "--out", "{tmp}/x.mp4", "--decisions", "-3"], "--decisions must be at least 1 (got -3)"),
        (["--run", "greedy", "--out", "{tmp}/x.mp4", "--fps", "0"], "--fps must be above 0"),
        (["--run", "greedy", "--out", "{tmp}/nowhere/x.mp4"], "folder {tmp}/nowhere does not exist"),
        (
            ["--run", "greedy", "--out", "{tmp}/x.mp4", "--compare", "random", "random", "greedy", "random"],
            "at most 4 policies side by side",
        ),
        (["--run", "{tmp}", "--out", "{tmp}/x.mp4"], "is neither a run folder"),
        (["--run", "greedy", "--out", "{tmp}/x.mp4", "--layout", "moon"], "unknown layout 'moon'"),
        (["--recording", "{tmp}/none.npz", "--out", "{tmp}/x.mp4"], "no recording at {tmp}/none.npz"),
        (["--recording", "{tmp}/bad.npz", "--out", "{tmp}/x.gif"], "is not a readable ism-lab recording"),
        (["--recording", "{tmp}/bad.npz", "--out", "{tmp}/x.gif", "--robots", "3"], "a recording has played already"),
    ],
)
def test_bad_input_is_refused_before_anything_is_written(tmp_path, capsys, args, needle):
    (tmp_path / "bad.npz").write_bytes(b"PK\x03\x04 broken")
    before = sorted(p.name for p in tmp_path.iterdir())
    code, text = render(capsys, *[a.format(tmp=tmp_path) for a in args])
    assert code == 2 and needle.format(tmp=tmp_path) in text, text
    assert len(text.splitlines()) == 1 and "Traceback" not in text
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_long_labels_and_captions_stay_over_their_own_floor():
    """Floors side by side at a small size: a caption longer than its column is set smaller
    or cut short, never written over the next floor's (the gap between columns stays blank)."""
    from ism_lab.drawing.frames import BACKGROUND

    empty = np.zeros((0, 2, 2))
    painter = Painter(
        [FloorScene("office_commnet_seed0_with_a_long_name", 100, 1, empty), FloorScene("b", 100, 1, empty)],
        floor_px=120,
    )
    caption = "episode 1, decision 150: score 104.0, packages 56, trash 0"
    state = {"robots": [], "headings": [], "packages": [], "trash": [], "caption": caption}
    picture = painter.paint([state, state])
    (x0, y0), (x1, _) = painter.origins
    header = picture[y0 - Painter.HEADER : y0, x0 + painter.column_w : x1]
    assert (header == BACKGROUND).all()
    assert (picture[y0 - Painter.HEADER : y0, x0 : x0 + painter.column_w] != BACKGROUND).any()  # the text is there
