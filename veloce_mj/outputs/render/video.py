"""Videos and stills of a run: frames rendered by a
:class:`~veloce_mj.outputs.render.painter.RunPainter` and written by
:mod:`~veloce_mj.outputs.render.encode`.

A video shows the whole run (frame times in :mod:`~veloce_mj.outputs.render.track`); frames go to
the encoder one at a time, so memory stays flat in the video's length. Videos are rendered
without multisampling (:data:`VIDEO_SAMPLES`): on the software renderer 4 samples make each
frame markedly slower, and motion hides the jagged edges; a still keeps the scene's 4.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from veloce_mj.errors import VeloceError
from veloce_mj.outputs.render.encode import STILL_SUFFIXES, VIDEO_SUFFIXES, VideoWriter, write_png
from veloce_mj.outputs.render.painter import RunPainter
from veloce_mj.outputs.render.stage import DEFAULT_CAMERA
from veloce_mj.outputs.render.track import frame_count, frame_times

if TYPE_CHECKING:
    from veloce_mj.engine.simulation import SimulationResult

#: Multisamples of video frames (None: the scene's ``offsamples``).
VIDEO_SAMPLES: int | None = 0
DEFAULT_SIZE = (640, 480)
DEFAULT_FPS = 30.0


@dataclass(frozen=True)
class RenderStats:
    """What a render wrote.

    Attributes
    ----------
    path : Path
        The file.
    frames : int
        Frames written.
    width, height : int
        Frame size, pixels.
    seconds : float
        Wall time of rendering and encoding, s.
    start, end : float
        Run times of the first and last frame, s.
    """

    path: Path
    frames: int
    width: int
    height: int
    seconds: float
    start: float
    end: float

    @property
    def frames_per_second(self) -> float:
        """Frames rendered and encoded per wall-clock second."""
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


def check_output(path: str | Path) -> str:
    """The kind of output ``path`` names ("video" or "still").

    Raises
    ------
    VeloceError
        A suffix other than .mp4, .gif, .png.
    """
    suffix = Path(path).suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return "video"
    if suffix in STILL_SUFFIXES:
        return "still"
    known = ", ".join((*VIDEO_SUFFIXES, *STILL_SUFFIXES))
    raise VeloceError(f"--out {path}: unknown picture format (use {known})")


#: Highest frame rate of a video, frames/s (video players and encoders go to about 240).
MAX_FPS = 1000.0


def check_video_arguments(fps: float, speed: float, size: tuple[int, int]) -> None:
    """Refuse a frame rate, playback speed or picture size that makes no video: checked
    before any work (the run's own frame limit is :func:`check_frame_count`'s).

    Raises
    ------
    VeloceError
        ``fps`` outside (0, :data:`MAX_FPS`], ``speed`` not positive and finite, a side of
        ``size`` outside [16, 4096] pixels.
    """
    if not 0 < fps <= MAX_FPS:
        raise VeloceError(f"--fps: expected a frame rate in (0, {MAX_FPS:g}] frames/s, got {fps:g}")
    if not 0 < speed < math.inf:
        raise VeloceError(f"--speed: expected a positive number, got {speed:g}")
    if min(size) < 16 or max(size) > 4096:
        raise VeloceError(f"--size {size[0]}x{size[1]}: each side between 16 and 4096 pixels")


def check_frame_count(result: SimulationResult, fps: float, speed: float) -> int:
    """The frames a video of ``result`` takes, refused when more than its recorded rows: a
    frame shows one instant, and slower playback than one row per frame only repeats rows
    (``--speed 1e-9`` asked for 2.3 TiB of frame times).

    Raises
    ------
    VeloceError
        More frames than recorded rows, with the speed that would fit.
    """
    span = float(result.t[-1] - result.t[0]) if len(result.t) else 0.0
    frames = frame_count(span, fps, speed)
    rows = len(result.t)
    if frames > max(rows, 2):
        lowest = span * fps / max(rows - 1, 1)
        raise VeloceError(
            f"--speed {speed:g} at {fps:g} fps asks for {frames:.3g} frames, more than the "
            f"run's {rows} recorded rows (one frame per row at most): use --speed >= "
            f"{lowest:.3g} or a lower --fps"
        )
    return frames


def render_video(
    result: SimulationResult,
    out: str | Path,
    camera: str = DEFAULT_CAMERA,
    size: tuple[int, int] = DEFAULT_SIZE,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    scene: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RenderStats:
    """Write a video (.mp4 or .gif) of the whole run.

    Parameters
    ----------
    result : SimulationResult
        The run.
    out : str or Path
        Output file.
    camera : str, optional
        Camera of the scene.
    size : tuple, optional
        (width, height), pixels.
    fps : float, optional
        Frames per second of the video.
    speed : float, optional
        Playback speed, multiple of real time.
    scene : str or Path, optional
        MJCF scene (default: the shipped ``scene.xml``).
    progress : callable, optional
        Called with (frames done, frames in all) after each frame.

    Raises
    ------
    VeloceError
        Bad arguments, unknown camera, a run with fewer than two rows.
    RenderBackendError
        No OpenGL backend works.
    OutputError
        The file cannot be written.
    """
    check_video_arguments(fps, speed, size)
    check_frame_count(result, fps, speed)
    if check_output(out) != "video":
        raise VeloceError(f"--out {out}: a video is written as .mp4 or .gif")
    start = _time.perf_counter()
    width, height = size
    with RunPainter(result, camera, width, height, scene, speed, VIDEO_SAMPLES) as painter:
        times = frame_times(painter.track.start, painter.track.end, fps, speed)
        writer = VideoWriter(out, width, height, fps)
        try:
            for k, t in enumerate(times):
                writer.write(painter.picture(float(t)))
                if progress is not None:
                    progress(k + 1, len(times))
        except BaseException:
            writer.abort()
            raise
        writer.close()
    return RenderStats(
        Path(out),
        len(times),
        width,
        height,
        _time.perf_counter() - start,
        float(times[0]),
        float(times[-1]),
    )


def render_still(
    result: SimulationResult,
    out: str | Path,
    time: float | None = None,
    camera: str = DEFAULT_CAMERA,
    size: tuple[int, int] = DEFAULT_SIZE,
    scene: str | Path | None = None,
) -> RenderStats:
    """Write a still (.png) of the run at ``time`` s (default: its last instant, where the
    trail shows the whole path).

    Raises
    ------
    VeloceError
        Bad arguments, unknown camera, ``time`` outside the run.
    RenderBackendError
        No OpenGL backend works.
    OutputError
        The file cannot be written.
    """
    check_video_arguments(1.0, 1.0, size)
    if check_output(out) != "still":
        raise VeloceError(f"--out {out}: a still is written as .png")
    start = _time.perf_counter()
    width, height = size
    with RunPainter(result, camera, width, height, scene) as painter:
        track = painter.track
        t = track.end if time is None else float(time)
        if not track.start - 1e-9 <= t <= track.end + 1e-9:
            raise VeloceError(f"--time {t:g}: outside the run ({track.start:g} to {track.end:g} s)")
        write_png(out, painter.picture(t))
    return RenderStats(Path(out), 1, width, height, _time.perf_counter() - start, t, t)
