"""Recording what the scene plays, replaying a recording on its timeline, and the Export
tab's video of what is on screen.

* Record / Stop: every decision of the live world (training or a watched policy) or of
  every arena floor goes into a `theatre.recording.Recorder`; Stop saves it as
  `<runs>/recordings/<time>_<what>.npz` (never in a watched folder). A change the
  recording cannot span (a new layout or mode) saves what was recorded and says so,
  and so does a change of what the scene shows.
* Replay: the recording picked in the Runs tab replaces the scene; the timeline plays,
  pauses, scrubs and steps it, and the ISM panel shows the decision on screen.
* Export video: a replay films its recording; anything else films the next decisions
  the scene plays, as it plays them. The frames are drawn and encoded on a thread of
  their own (`theatre.film`); the browser downloads the file.

Handlers run on the loop thread and raise `UserError` for what cannot be done, before
changing anything; the video thread only hands its result back (VIDEO_DONE).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ism_lab.dashboard.arena_actions import stamp_name
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.context import Context, Controller
from ism_lab.dashboard.inputs import whole
from ism_lab.dashboard.replay import REPLAY_SPEEDS
from ism_lab.dashboard.settings import MAX_VIDEO_DECISIONS, VIDEO_FORMATS
from ism_lab.dashboard.views import ReplayView
from ism_lab.errors import UserError
from ism_lab.theatre import catalog as cat
from ism_lab.theatre.film import film_states
from ism_lab.theatre.recording import SUFFIX, load_recording

if TYPE_CHECKING:
    from ism_lab.dashboard.views import Take
    from ism_lab.drawing.frames import FloorScene

MAX_RECORDED = 10_000  # decisions (17 minutes at real time): then the recording is saved and stops


class VideoCapture:
    """The next `decisions` decisions of what the scene plays, kept for a video."""

    def __init__(self, scenes: list[FloorScene], decisions: int, path: Path, ism: bool, client) -> None:
        self.scenes, self.left, self.path, self.ism, self.client = scenes, decisions, path, ism, client
        self.states: list[list[dict]] = []


def recordings_index(folder: Path) -> list[dict]:
    """The recordings in `folder`, newest last: name, decisions, floors, created; an
    unreadable file is listed with its problem (nothing is read but each file's metadata)."""
    import json

    out = []
    for path in sorted(folder.glob(f"*{SUFFIX}")) if folder.is_dir() else []:
        row = {"name": path.name, "path": path, "decisions": None, "floors": [], "created": "", "problem": None}
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(z["meta"].tobytes().decode())
            row.update(
                decisions=int(meta["decisions"]),
                floors=[f["label"] for f in meta["floors"]],
                created=str(meta.get("created", "")),
            )
        except Exception as exc:  # noqa: BLE001 - listed as it is; replaying it gives the full message
            row["problem"] = f"unreadable ({type(exc).__name__})"
        out.append(row)
    return out


class RecordController(Controller):
    """The Record button, the replay's timeline and the Export tab's video."""

    def __init__(self, ctx: Context) -> None:
        super().__init__(ctx)
        self.panels = ctx.panels
        self.runs_root = ctx.runs_root
        self.watch_paths = ctx.watch_paths
        self.download = ctx.download
        self.submit = ctx.submit
        self.take: Take | None = None  # the recording in progress
        self.capture: VideoCapture | None = None  # the decisions a video is being made of
        self._filming = False  # a video is being drawn and encoded on its own thread
        self.last_video: Path | None = None

    @property
    def recordings_dir(self) -> Path:
        return self.runs_root / "recordings"

    # -- recording --------------------------------------------------------------------------
    def record(self, client) -> None:
        """Record what the scene plays, or stop and save the recording."""
        if self.state.theatre.recording is not None:
            self._stop_recording(client, None)
            return
        view = self.stage.shown
        label = view.label()
        name = stamp_name(label) + SUFFIX
        cat.ensure_outside(self.recordings_dir / name, self.watch_paths)
        self.take = view.start_take()  # a replay refuses: it is a recording already
        self.state.theatre.recording = name
        self.notify(client, f"Recording {label}: press Stop recording to save it")

    def _record_decision(self, rewards) -> None:
        """After each decision of the view on screen (the loop's hook)."""
        take = self.take
        if take is None:
            return
        try:
            take.add(rewards)
        except UserError as exc:  # a new layout or mode: what was recorded is kept
            self._stop_recording(None, str(exc))
            return
        if len(take) > MAX_RECORDED:
            self._stop_recording(None, f"it reached {MAX_RECORDED:,} decisions")

    def _stop_recording(self, client, reason: str | None) -> None:
        """Save the recording in progress, if any (`reason`: why it stops on its own)."""
        name = self.state.theatre.recording
        if name is None:
            return
        self.state.theatre.recording = None
        path = self.recordings_dir / name
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            take, self.take = self.take, None
            assert take is not None
            decisions = take.save(path, self.watch_paths)
        except UserError as exc:
            self.notify(client, f"the recording was not saved: {exc}", error=True)
            return
        why = f" (recording stopped: {reason})" if reason else ""
        self.state.theatre.recording_selected = name
        self._show_recordings()
        self.notify(client, f"Saved {decisions:,} decisions as {path}{why}", title="Recorded")

    # -- replay -----------------------------------------------------------------------------
    def select_recording(self, client, value) -> None:
        self.state.theatre.recording_selected = value

    def replay(self, client, name: str | None = None) -> None:
        name = name or self.state.theatre.recording_selected
        known = {r["name"] for r in recordings_index(self.recordings_dir)}
        if not name or name not in known:
            raise UserError(
                "no recording picked: record one (the Record button over the tabs), then pick it "
                "in the Runs tab's Recordings"
            )
        recording = load_recording(self.recordings_dir / name)  # refuses a corrupt file
        stage = self.stage
        back = stage.replay.back if stage.replay is not None and stage.shown is stage.replay else stage.shown
        t = self.state.theatre
        stage.replay = ReplayView(recording, name, t, back)
        t.replay, t.replay_decision, t.replay_playing = name, 0, True
        if t.arena_ism_floor >= stage.replay.floors:
            t.arena_ism_floor = 0
        self._show(stage.replay, client)

    def replay_play(self, client) -> None:
        r = self._replay()
        t = self.state.theatre
        if not t.replay_playing and r.cursor.position >= r.cursor.last:
            r.cursor.seek(0)  # at the end, Play starts again
        t.replay_playing = not t.replay_playing
        t.replay_decision = r.cursor.position

    def replay_seek(self, client, value) -> None:
        r = self._replay()
        self.state.theatre.replay_decision = r.cursor.seek(whole("decision", value, 0, r.cursor.last))
        self.state.theatre.replay_playing = False  # scrubbing holds the picture where it was put
        self.panels.replay_bar.moved_by_user(r.cursor.position)

    def replay_back(self, client) -> None:
        r = self._replay()
        self.state.theatre.replay_playing = False
        self.state.theatre.replay_decision = r.cursor.seek(r.cursor.position - 1)

    def replay_forward(self, client) -> None:
        r = self._replay()
        self.state.theatre.replay_playing = False
        self.state.theatre.replay_decision = r.cursor.seek(r.cursor.position + 1)

    def replay_speed(self, client, value) -> None:
        if value not in REPLAY_SPEEDS.values():
            raise UserError(
                f"replay speed must be one of {', '.join(str(v) for v in REPLAY_SPEEDS.values())}, got {value!r}"
            )
        self.state.theatre.replay_speed = float(value)

    def replay_close(self, client) -> None:
        r = self.stage.replay
        if r is None or self.stage.shown is not r:
            return
        self.stage.replay = None
        self.state.theatre.replay = None
        self.state.theatre.replay_playing = False
        self._show(r.back, client)

    def _replay(self) -> ReplayView:
        r = self.stage.replay
        if r is None or self.stage.shown is not r:
            raise UserError("no replay on screen: pick a recording in the Runs tab and press Replay")
        return r

    def _show_recordings(self) -> None:
        rows = recordings_index(self.recordings_dir)
        names = [r["name"] for r in rows]
        t = self.state.theatre
        if t.recording_selected not in names:
            t.recording_selected = names[-1] if names else None
        if rows:
            lines = []  # a list, not a table: it wraps to the panel's width
            for r in rows[-15:]:
                what = r["problem"] or ", ".join(r["floors"])
                n = "-" if r["decisions"] is None else f"{r['decisions'] - 1:,}"
                lines.append(f"- **{r['name'].removesuffix(SUFFIX)}**: {n} decisions; {what}")
            info = f"In `{self.recordings_dir}`:\n\n" + "\n".join(lines)
        else:
            info = f"None yet in `{self.recordings_dir}`: press Record (over the tabs) while the scene plays."
        self.panels.runs.show_recordings(names, t.recording_selected, info)

    # -- video --------------------------------------------------------------------------------
    def set_video_format(self, client, value) -> None:
        if value not in VIDEO_FORMATS:
            raise UserError(f"video format must be one of {', '.join(VIDEO_FORMATS)}, got {value!r}")
        self.state.theatre.video_format = value

    def set_video_length(self, client, value) -> None:
        self.state.theatre.video_decisions = whole("video length (decisions)", value, 1, MAX_VIDEO_DECISIONS)

    def set_video_ism(self, client, value) -> None:
        if not isinstance(value, bool):
            raise UserError(f"ISM beside each floor: expected on or off, got {value!r}")
        self.state.theatre.video_ism = value

    def export_video(self, client) -> None:
        """A replay: its recording, whole. Otherwise the next decisions the scene plays."""
        if self.capture is not None or self._filming:
            raise UserError("a video is being made already; wait for it to download")
        t = self.state.theatre
        folder = cat.ensure_outside(self.runs_root / "videos", self.watch_paths)
        view = self.stage.shown
        label = view.label()
        path = folder / (stamp_name(label) + VIDEO_FORMATS[t.video_format])
        folder.mkdir(parents=True, exist_ok=True)
        whole = view.film_whole(path, t.video_ism, self.watch_paths)
        if whole is not None:  # a replay films its recording
            make, what = whole
            self._film(client, path, make)
            self.notify(client, f"Filming {what}...")
            return
        self.capture = VideoCapture(view.video_floors(), t.video_decisions, path, t.video_ism, client)
        self._capture_now()
        self.notify(client, f"Filming the next {self.capture.left:,} decisions of {label}...")

    def _capture_now(self) -> None:
        """One picture's states, the way the scene has them now."""
        assert self.capture is not None
        self.capture.states.append(self.stage.shown.video_state())

    def _captured_decision(self) -> None:
        """After each decision of the scene while a video is being captured."""
        cap = self.capture
        if cap is None:
            return
        self._capture_now()
        cap.left -= 1
        if cap.left <= 0:
            self.capture = None
            self._film(
                cap.client,
                cap.path,
                lambda: film_states(cap.path, cap.scenes, cap.states, ism=cap.ism, watched=self.watch_paths),
            )

    def _abort_capture(self, reason: str) -> None:
        if self.capture is not None:
            client, self.capture = self.capture.client, None
            self.notify(client, f"the video was not made: {reason}", error=True)

    def _film(self, client, path: Path, make: Callable[[], Path]) -> None:
        """Draw and encode on a thread of its own; the loop hears back via VIDEO_DONE."""
        self._filming = True

        def work() -> None:
            try:
                out = make()
                data = out.read_bytes()
            except Exception as exc:  # noqa: BLE001 - reported, the loop goes on
                self.submit(Cmd.VIDEO_DONE, client, path=str(path), error=str(exc))
                return
            self.download(client, out.name, data)
            self.submit(Cmd.VIDEO_DONE, client, path=str(out))

        threading.Thread(target=work, name="ism-lab-video", daemon=True).start()

    def video_done(self, client, path: str, error: str | None = None) -> None:
        """The video thread's result, shown by the loop thread."""
        self._filming = False
        if error:
            self.notify(client, f"the video failed: {error}", error=True)
            return
        self.last_video = Path(path)
        self.panels.video_info.content = f"Last video: `{path}`"
        self.notify(client, f"Wrote {path}", title="Video")
