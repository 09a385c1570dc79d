"""Writing rendered frames to a file: MP4 and GIF streamed to ffmpeg, PNG with Pillow.

Video frames go to an ``ffmpeg`` process through a pipe as they are rendered, so memory does
not grow with the video's length (for an MP4: H.264, ``yuv420p``, ``+faststart`` so that a
browser plays it while it loads). A GIF gets one palette for the whole animation
(``palettegen`` then ``paletteuse``, ordered dither): ffmpeg keeps its frames until the end
to build it, so a GIF is for short clips. The ffmpeg program is the one the
``imageio-ffmpeg`` package ships (no system ffmpeg needed).
"""

from __future__ import annotations

import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path
from typing import IO

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import OutputError, VeloceError

#: File suffixes and what they hold.
VIDEO_SUFFIXES = (".mp4", ".gif")
STILL_SUFFIXES = (".png",)
#: Encoder settings: x264 constant quality (lower is better; 23 is its default) and preset.
MP4_CRF = 23
MP4_PRESET = "veryfast"
#: Colours of a GIF's palette (fewer: smaller files; the scene needs few).
GIF_COLOURS = 96


def ffmpeg_exe() -> str:
    """The ffmpeg program shipped by ``imageio-ffmpeg``.

    Raises
    ------
    VeloceError
        ``imageio-ffmpeg`` is not installed.
    """
    try:
        import imageio_ffmpeg
    except ImportError:
        raise VeloceError(
            "writing a video needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
            "a still (--out FILE.png) does not"
        ) from None
    return str(imageio_ffmpeg.get_ffmpeg_exe())


def _video_arguments(path: Path) -> list[str]:
    """ffmpeg's output options for ``path``'s format."""
    if path.suffix.lower() == ".gif":
        graph = (
            f"split[a][b];[a]palettegen=max_colors={GIF_COLOURS}:stats_mode=full[p];"
            "[b][p]paletteuse=dither=bayer:bayer_scale=3:diff_mode=rectangle"
        )
        return ["-filter_complex", graph, "-loop", "0"]
    return [
        "-c:v",
        "libx264",
        "-preset",
        MP4_PRESET,
        "-crf",
        str(MP4_CRF),
        "-pix_fmt",
        "yuv420p",
        "-movflags",
        "+faststart",
    ]


class VideoWriter:
    """Frames of one size streamed to an ffmpeg process writing ``path`` (.mp4 or .gif).

    Parameters
    ----------
    path : str or Path
        Output file (its folder is created).
    width, height : int
        Frame size, pixels (even, for an MP4).
    fps : float
        Frames per second.

    Raises
    ------
    VeloceError
        Odd size for an MP4, or ``imageio-ffmpeg`` missing.
    OutputError
        The folder cannot be created.
    """

    def __init__(self, path: str | Path, width: int, height: int, fps: float) -> None:
        self.path = Path(path)
        self.width, self.height = int(width), int(height)
        if self.path.suffix.lower() == ".mp4" and (self.width % 2 or self.height % 2):
            raise VeloceError(
                f"--size {self.width}x{self.height}: an MP4 needs an even width and height"
            )
        exe = ffmpeg_exe()
        _make_folder(self.path)
        rate = str(Fraction(fps).limit_denominator(1001))
        command = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"]
        command += ["-s", f"{self.width}x{self.height}", "-r", rate, "-i", "-", "-an"]
        command += [*_video_arguments(self.path), str(self.path)]
        self._log: IO[bytes] = tempfile.TemporaryFile()  # ffmpeg's complaints, read on failure
        self._process = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log
        )
        self.frames = 0

    def write(self, frame: npt.NDArray[np.uint8]) -> None:
        """Send one RGB frame (height, width, 3) to the encoder."""
        if frame.shape != (self.height, self.width, 3):
            raise ValueError(f"frame {frame.shape}, expected {(self.height, self.width, 3)}")
        stdin = self._process.stdin
        assert stdin is not None  # opened with PIPE
        try:
            stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
        except BrokenPipeError:
            self._fail()
        self.frames += 1

    def close(self) -> None:
        """Finish the file (waits for the encoder)."""
        stdin = self._process.stdin
        if stdin is not None and not stdin.closed:
            try:
                stdin.close()
            except BrokenPipeError:
                pass
        if self._process.wait() != 0:
            self._fail()
        self._log.close()

    def abort(self) -> None:
        """Stop the encoder and remove the partial file."""
        self._process.kill()
        self._process.wait()
        self._log.close()
        self.path.unlink(missing_ok=True)

    def _fail(self) -> None:
        self._process.kill()
        self._process.wait()
        self._log.seek(0)
        said = self._log.read().decode(errors="replace").strip().splitlines()
        self._log.close()
        why = said[-1] if said else f"ffmpeg exited with status {self._process.returncode}"
        raise OutputError(f"cannot write {self.path}: {why}")


def write_png(path: str | Path, frame: npt.NDArray[np.uint8]) -> Path:
    """Write one RGB frame (height, width, 3) as a PNG; returns the path.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    from PIL import Image

    out = Path(path)
    _make_folder(out)
    try:
        Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8)).save(out, optimize=True)
    except OSError as exc:
        raise OutputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return out


def _make_folder(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create output folder {path.parent}: {exc.strerror or exc}"
        ) from None
