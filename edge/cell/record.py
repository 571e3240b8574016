"""Pictures of the cell: a fixed camera rendered headless (pybullet's TinyRenderer, no GPU or display needed) into
an animated GIF with Pillow."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pybullet as p
from PIL import Image

from edge.cell.config import RecordConfig

log = logging.getLogger(__name__)

# Looking at the bench from the operators' side, high enough to see the rack behind the hand-over zones.
CAMERA_TARGET = (-0.2, 0.0, 0.85)
CAMERA_DISTANCE_M = 1.75
CAMERA_YAW_DEG, CAMERA_PITCH_DEG = 65.0, -30.0
FOV_DEG = 50.0


class GifRecorder:
    def __init__(self, client: int, cfg: RecordConfig):
        self.client, self.cfg = client, cfg
        self.frames: list[Image.Image] = []
        self._view = p.computeViewMatrixFromYawPitchRoll(CAMERA_TARGET, CAMERA_DISTANCE_M, CAMERA_YAW_DEG,
                                                         CAMERA_PITCH_DEG, 0.0, 2, physicsClientId=client)
        self._proj = p.computeProjectionMatrixFOV(FOV_DEG, cfg.width / cfg.height, 0.05, 5.0, physicsClientId=client)

    def capture(self) -> Image.Image:
        _, _, rgba, _, _ = p.getCameraImage(self.cfg.width, self.cfg.height, self._view, self._proj,
                                            renderer=p.ER_TINY_RENDERER, physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.cfg.height, self.cfg.width, 4)[:, :, :3]
        frame = Image.fromarray(rgb)
        self.frames.append(frame)
        return frame

    def save(self, path: str | Path, time_step_s: float) -> Path | None:
        """Write the frames as a looping GIF playing at sim speed; None when nothing was captured."""
        if not self.frames:
            log.warning("no frames captured: %s not written", path)
            return None
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        frame_ms = max(20, round(1000 * time_step_s * self.cfg.every_n_steps))  # GIF delays are in 10 ms units
        self.frames[0].save(path, save_all=True, append_images=self.frames[1:], duration=frame_ms, loop=0,
                            optimize=False)
        log.info("wrote %s: %d frames, %d ms each", path, len(self.frames), frame_ms)
        return path
