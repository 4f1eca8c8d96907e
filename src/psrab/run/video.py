"""Videos of greedy episodes with the numbers drawn on the frames; two runs side by side on the same tasks.

``psrab render RUN_A RUN_B --out compare.mp4`` plays the same task seeds for both runs (e.g. trained with
and without the bias) in two panels, left A, right B. Each panel carries its run's label at the top and
the step, L1 (to the reference pose, rad^2) and success at the bottom; episodes follow one another.
"""

from __future__ import annotations

import itertools
import subprocess
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from psrab.run.config import TrainConfig
from psrab.run.evaluate import load_run, record_episode
from psrab.run.policy import Policy, PolicyChoice
from psrab.run.seeds import VALIDATION_SEED

PANEL_GAP = 8
"""Width (px) of the dark strip between two panels."""
FPS = 20
"""Video frame rate: one frame per control step, so episodes play in real time (20 Hz)."""


def write_mp4(frames: Iterable[np.ndarray], path: str | Path) -> Path:
    """Encode ``frames`` (each (height, width, 3) uint8, px, all of one size with even sides) as an H.264 mp4 (yuv420p,
    ``FPS`` frames/s) at ``path``, by an ffmpeg process (imageio-ffmpeg's binary) reading the raw frames on its stdin.

    ffmpeg is started by ``posix_spawn`` (``close_fds=False``, no ``preexec_fn``, no new session or process group;
    this process's descriptors are not inheritable, PEP 446, so none leaks into it), never by a ``fork`` of this
    process: a fork after JAX has started its threads may deadlock the child, and JAX warns of it ("os.fork() was
    called"), as imageio's writer makes it do (it forks to put ffmpeg in a process group of its own). ffmpeg shares
    the terminal's process group, so Ctrl-C stops both. If ``frames`` or ffmpeg fails, no file is left at ``path``.

    Raises:
        ValueError: no frames, or a frame that is not (height, width, 3) uint8 with even sides of the first's size.
        RuntimeError: ffmpeg failed (with its error output).
    """
    from imageio_ffmpeg import get_ffmpeg_exe

    path, frames = Path(path), iter(frames)
    first = next(frames, None)
    if first is None:
        raise ValueError(f"no frames to write to {path}")
    shape = first.shape
    if len(shape) != 3 or shape[2] != 3 or shape[0] % 2 or shape[1] % 2 or first.dtype != np.uint8:
        raise ValueError(f"frames must be (height, width, 3) uint8 with even sides, got {shape} {first.dtype}")
    raw = ["-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{shape[1]}x{shape[0]}", "-pix_fmt", "rgb24", "-r", str(FPS)]
    h264 = ["-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p"]  # x264's default quality, as imageio's writer
    with tempfile.TemporaryFile() as errors:  # a file, not a pipe: ffmpeg never blocks on a full one
        ffmpeg = subprocess.Popen(
            [get_ffmpeg_exe(), "-y", *raw, "-i", "-", *h264, "-v", "error", str(path)],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=errors,
            close_fds=False,
        )
        assert ffmpeg.stdin is not None
        try:
            for frame in itertools.chain([first], frames):
                if frame.shape != shape or frame.dtype != np.uint8:
                    raise ValueError(f"every frame must be {shape} uint8 as the first, got {frame.shape} {frame.dtype}")
                ffmpeg.stdin.write(np.ascontiguousarray(frame).tobytes())
        except BrokenPipeError:  # ffmpeg has exited: its error output says why
            pass
        except BaseException:
            ffmpeg.kill()
            ffmpeg.communicate()
            path.unlink(missing_ok=True)
            raise
        ffmpeg.communicate()
        if ffmpeg.returncode != 0:
            path.unlink(missing_ok=True)
            errors.seek(0)
            message = errors.read().decode(errors="replace").strip()
            raise RuntimeError(f"ffmpeg failed writing {path} (exit {ffmpeg.returncode}): {message}")
    return path


def rendering_error() -> str | None:
    """Why MuJoCo cannot render offscreen here (the error of a 16 x 16 px test render), or None when it can."""
    import mujoco

    model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
    try:
        with mujoco.Renderer(model, 16, 16) as renderer:
            renderer.update_scene(mujoco.MjData(model))
            renderer.render()
    except Exception as error:  # any failure to make or use a GL context means: no rendering on this machine
        return f"{type(error).__name__}: {error}".splitlines()[0]
    return None


def annotate(frame: np.ndarray, top: str, bottom: str) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 with ``top`` and ``bottom`` written on dark bands along its edges."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image, "RGBA")
    font = ImageFont.load_default(size=max(10, frame.shape[0] // 22))
    line = font.getbbox("Ag")[3] + 6
    for text, y in ((top, 0), (bottom, frame.shape[0] - line)):
        draw.rectangle((0, y, frame.shape[1], y + line), fill=(0, 0, 0, 150))
        draw.text((6, y + 3), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(image)


def status_line(step: int, info: dict[str, Any], reached: bool) -> str:
    """The bottom line of a frame: step, L1 and success now (and whether it was reached before)."""
    l1 = f"{float(info['l1']):.3f}" if "l1" in info else "-"
    not_now = "reached" if reached else "no"
    success = ("yes" if info["is_success"] else not_now) if "is_success" in info else "-"  # -: a task without it
    return f"step {step}   L1 {l1}   success {success}"


def episode_frames(
    config: TrainConfig, policy: Policy, seed: int, width: int, height: int, label: str
) -> list[np.ndarray]:
    """One greedy episode on task seed ``seed``, annotated: (steps + 1) frames (height, width, 3) uint8."""
    frames, infos = record_episode(config, policy, seed, width=width, height=height)
    before = {"is_success": False} if "is_success" in infos[0] else {}  # the reset state: not yet succeeded
    annotated, reached = [annotate(frames[0], label, status_line(0, before, False))], False
    for step, (frame, info) in enumerate(zip(frames[1:], infos, strict=True), start=1):
        reached |= bool(info.get("is_success", False))
        annotated.append(annotate(frame, label, status_line(step, info, reached)))
    return annotated


def side_by_side(panels: list[list[np.ndarray]]) -> list[np.ndarray]:
    """Frames of equal-length panels placed left to right with ``PANEL_GAP`` dark pixels between them."""
    lengths = {len(frames) for frames in panels}
    if len(lengths) != 1:
        raise ValueError(f"panels must have as many frames each, got {[len(f) for f in panels]}")
    height = panels[0][0].shape[0]
    gap = np.full((height, PANEL_GAP, 3), 30, np.uint8)
    joined = []
    for frames in zip(*panels, strict=True):
        parts = [part for frame in frames for part in (gap, frame)][1:]
        joined.append(np.concatenate(parts, axis=1))
    return joined


def render_runs(
    run_dirs: list[str | Path],
    out: str | Path,
    seed: int = VALIDATION_SEED,
    episodes: int = 1,
    width: int = 480,
    height: int = 360,
    policy: PolicyChoice = "last",
) -> Path:
    """Write a video of ``episodes`` greedy episodes (task seeds ``seed``, ``seed + 1``, ...) of one run, or of
    two runs of the same task side by side; frames are ``height`` x (n ``width`` + gaps) pixels, 20 fps. Each run
    plays its ``policy``: ``last`` (``policy.npz``) or ``best`` (the best validated one, ``policy_best.npz``).

    Raises:
        ValueError: for other than one or two runs, runs of different tasks, odd frame sizes, episodes < 1.
    """
    if not 1 <= len(run_dirs) <= 2:
        raise ValueError(f"give one run, or two to compare side by side; got {len(run_dirs)}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if width % 2 or height % 2 or width < 64 or height < 48:
        raise ValueError(f"width and height must be even and at least 64 x 48 px (video), got {width} x {height}")
    runs = [(Path(run), *load_run(run, policy)) for run in run_dirs]
    tasks = {config.task for _, config, _ in runs}
    if len(tasks) != 1:
        raise ValueError(f"runs to compare must be of the same task, got {sorted(tasks)}")
    tags = [""] if len(runs) == 1 else ["A: ", "B: "]
    labels = [
        f"{tag}{path.name} ({config.algorithm} {config.task}, bias={config.bias.objective}"
        f"{', best policy' if policy == 'best' else ''})"
        for tag, (path, config, _) in zip(tags, runs, strict=True)
    ]

    def frames() -> Iterator[np.ndarray]:
        for episode in range(episodes):
            panels = [
                episode_frames(config, policy, seed + episode, width, height, label)
                for (_, config, policy), label in zip(runs, labels, strict=True)
            ]
            yield from side_by_side(panels)

    return write_mp4(frames(), out)
