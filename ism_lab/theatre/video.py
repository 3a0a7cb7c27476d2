"""Frames (H, W, 3) uint8 into a video file, streamed: memory stays flat however long.

* `.mp4`: H.264 (libx264, yuv420p, so every player opens it) through imageio's FFMPEG
  plugin and the ffmpeg binary that the imageio-ffmpeg package ships; frames must have
  even sides (`frames.Painter` makes them so).
* `.gif`: Pillow's GIF encoder, one frame at a time (its GIF utilities `getheader` and
  `getdata`), every frame mapped to one fixed palette (`frames.PALETTE`, the colours the
  painter uses), so the colours stay exact and nothing is held back. Pillow's own
  multi-frame save (and imageio's Pillow writer) keep every frame until the end: 1000
  frames of two floors would be 1.7 GB.

`check_video_path` refuses an unknown extension before any work is done. The file is
written under a temporary name beside it and renamed when complete, so a failed or
interrupted render leaves no half video.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import GifImagePlugin, Image

from ism_lab.errors import UserError
from ism_lab.files import current_umask

SUFFIXES = (".mp4", ".gif")


def check_video_path(path: str | Path) -> Path:
    """The output path, if it names a video this can write into an existing folder."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UserError(
            f"cannot write {path.name}: unknown video extension {path.suffix or '(none)'!r}; "
            f"use {' or '.join(SUFFIXES)}"
        )
    if path.is_dir():
        raise UserError(f"{path} is a folder; give a file name ending in {suffix}")
    if not path.parent.exists():
        raise UserError(f"cannot write {path}: folder {path.parent} does not exist")
    return path


def _gif_palette(colours: list, fill: tuple[int, int, int] = (0, 0, 0)) -> Image.Image:
    """A palette image of `colours`, the rest of its 256 entries `fill`."""
    flat = [v for colour in colours for v in colour]
    pal = Image.new("P", (1, 1))
    pal.putpalette(flat + list(fill) * (256 - len(colours)))
    return pal


class _Mp4:
    def __init__(self, path: Path, fps: float):
        import imageio.v2 as imageio

        self.writer = imageio.get_writer(
            str(path),
            format="FFMPEG",
            mode="I",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=1,
            quality=None,
            output_params=["-preset", "veryfast", "-crf", "23"],
            ffmpeg_log_level="error",
        )

    def append(self, frame: np.ndarray) -> None:
        self.writer.append_data(frame)

    def close(self) -> None:
        self.writer.close()


class _Gif:
    def __init__(self, path: Path, fps: float):
        from ism_lab.drawing.frames import EXACT_ONLY, PALETTE

        self.fp = open(path, "wb")
        self.palette = _gif_palette(PALETTE)
        self.palette_entries = self.palette.getpalette() or []
        # the colours a pixel goes to the nearest of; a pixel exactly of one of EXACT_ONLY
        # (a door's) takes that one's entry (the rest filled with entry 0, which wins a tie)
        nearest = PALETTE[: len(PALETTE) - len(EXACT_ONLY)]
        self.nearest = _gif_palette(nearest, fill=nearest[0])
        self.exact = [(np.array(c, np.uint8), PALETTE.index(c)) for c in EXACT_ONLY]
        self.duration = max(10, int(round(1000 / fps / 10)) * 10)  # GIF delays are in 1/100 s
        self.started = False

    def append(self, frame: np.ndarray) -> None:
        im = Image.fromarray(frame).quantize(palette=self.nearest, dither=Image.Dither.NONE)
        index = None
        for colour, entry in self.exact:
            mask = (frame == colour).all(axis=-1)
            if mask.any():
                index = np.array(im) if index is None else index
                index[mask] = entry
        if index is not None:
            im = Image.fromarray(index, "P")
        im.putpalette(self.palette_entries)
        if not self.started:
            header, _ = GifImagePlugin.getheader(im, None, {"loop": 0, "duration": self.duration})
            self.fp.writelines(header)
            self.started = True
        self.fp.writelines(GifImagePlugin.getdata(im, (0, 0), duration=self.duration))

    def close(self) -> None:
        if not self.fp.closed:
            self.fp.write(b";")  # the GIF trailer
            self.fp.close()


class VideoWriter:
    """`with VideoWriter(path, fps) as out: out.append(frame)`; the file appears whole
    when the block ends without an error."""

    def __init__(self, path: str | Path, fps: float = 10.0):
        self.path = check_video_path(path)
        if not fps > 0:
            raise UserError(f"--fps must be above 0 (got {fps})")
        self.fps = float(fps)
        self.frames = 0
        self.size: tuple[int, int] | None = None
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=self.path.suffix.lower(), dir=self.path.parent)
        os.close(fd)
        self.tmp = Path(tmp)
        self._out = (_Mp4 if self.path.suffix.lower() == ".mp4" else _Gif)(self.tmp, self.fps)

    def append(self, frame: np.ndarray) -> None:
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"a frame is (H, W, 3) uint8, got {frame.shape}")
        size = frame.shape[:2]
        if self.size is None:
            if self.path.suffix.lower() == ".mp4" and (size[0] % 2 or size[1] % 2):
                raise ValueError(f"an mp4 frame needs even sides, got {size}")
            self.size = size
        elif size != self.size:
            raise ValueError(f"frame {self.frames} is {size}, the video {self.size}")
        self._out.append(frame)
        self.frames += 1

    def close(self) -> Path:
        self._out.close()
        if self.frames == 0:
            self.abort()
            raise UserError(f"no frames to write into {self.path}")
        os.chmod(self.tmp, 0o666 & ~current_umask())
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        try:
            self._out.close()
        except Exception:  # noqa: BLE001 - the writer is being thrown away
            pass
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
