"""Headless rendering of a simulated run to PNG frames or a video file, with no display.

MuJoCo renders off-screen through EGL (MUJOCO_GL=egl, which must be set before mujoco is first
imported: the nabi_sim package does so on a machine with no display). Output by path suffix:
- a directory (no suffix): numbered PNG frames;
- `.gif`: an animated GIF (Pillow), playable anywhere;
- `.mp4`: H.264 through an `ffmpeg` found on PATH (refused with a clear error when absent).
A tracking camera follows the base from the side (the sagittal plane is x-z).
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from nabi_model.errors import NabiError


class RenderError(NabiError):
    """Rendering is not possible here (no GL platform, no encoder) or the output is unusable."""


class RunRenderer:
    """Capture frames of a Simulation at `fps` of simulated time and write them out on close()."""

    def __init__(self, model, output: str | os.PathLike, fps: float = 30.0, width: int = 640,
                 height: int = 480, track_body: str = "base_link"):
        if not (0 < fps <= 240):
            raise ValueError(f"fps must be in (0, 240], got {fps}")
        self.output = Path(output)
        self.fps = float(fps)
        import mujoco
        if self.output.suffix == ".mp4" and shutil.which("ffmpeg") is None:
            raise RenderError("writing .mp4 needs ffmpeg on PATH; use a .gif file or a directory for PNG frames")
        if self.output.suffix not in ("", ".gif", ".mp4"):
            raise RenderError(f"unknown output kind {self.output.suffix!r}: use a directory, .gif or .mp4")
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # GL platform missing: say which and how to get one
            raise RenderError(f"no off-screen GL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}; "
                              "install libegl1 and libegl-mesa0, or use MUJOCO_GL=osmesa") from exc
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._camera.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, track_body)
        self._camera.distance = 2.2
        self._camera.azimuth = 90.0   # look along +y: the plane of travel (x-z) faces the camera
        self._camera.elevation = -10.0
        self._frames: list[np.ndarray] = []
        self._next_t = 0.0

    def maybe_capture(self, data) -> bool:
        """Capture a frame if one is due at data.time; returns whether it did."""
        if data.time + 1e-9 < self._next_t:
            return False
        self._renderer.update_scene(data, camera=self._camera)
        self._frames.append(self._renderer.render().copy())
        self._next_t += 1.0 / self.fps
        return True

    @property
    def frame_count(self) -> int:
        return len(self._frames)

    def close(self) -> Path:
        """Write the frames; returns the path written."""
        from PIL import Image
        if not self._frames:
            raise RenderError("no frame was captured")
        if self.output.suffix == "":
            self.output.mkdir(parents=True, exist_ok=True)
            for k, frame in enumerate(self._frames):
                Image.fromarray(frame).save(self.output / f"frame_{k:05d}.png")
        elif self.output.suffix == ".gif":
            self.output.parent.mkdir(parents=True, exist_ok=True)
            images = [Image.fromarray(f) for f in self._frames]
            images[0].save(self.output, save_all=True, append_images=images[1:],
                           duration=int(round(1000 / self.fps)), loop=0)
        else:
            height, width, _ = self._frames[0].shape
            self.output.parent.mkdir(parents=True, exist_ok=True)
            proc = subprocess.Popen(
                ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
                 "-s", f"{width}x{height}", "-r", str(self.fps), "-i", "-", "-pix_fmt", "yuv420p",
                 str(self.output)], stdin=subprocess.PIPE)
            for frame in self._frames:
                proc.stdin.write(frame.tobytes())
            proc.stdin.close()
            if proc.wait() != 0:
                raise RenderError(f"ffmpeg failed writing {self.output}")
        self._renderer.close()
        return self.output
