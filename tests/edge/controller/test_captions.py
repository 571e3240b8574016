"""The labels on the cell's GIF are the display's words: the gesture recognised, the last command, the cobot's mode,
drawn on every frame a controller-driven cell records (real pybullet, real grammar, simulated time)."""

import numpy as np
from PIL import Image

from edge.cell.sim import SimCell
from edge.controller.config import ControllerConfig
from edge.controller.loop import ControlLoop

from .messages import FAST_ROBOT, T0_US, gesture


def test_the_gif_frames_carry_gesture_command_and_mode(tmp_path):
    cfg = ControllerConfig(robot=FAST_ROBOT.model_copy(update={"record": FAST_ROBOT.record.model_copy(
        update={"every_n_steps": 24, "path": tmp_path / "cell.gif"})}))
    cell = SimCell(cfg.robot)
    try:
        loop = ControlLoop(cfg, cell)
        assert loop.captions() == ("gesture: -", "command: -", "cobot: idle")
        loop.on_gesture(gesture("TWO", 1, T0_US), T0_US)
        loop.on_gesture(gesture("GRAB", 2, T0_US + 100_000), T0_US + 100_000)
        for i in range(48):
            loop.step(T0_US + 100_000 + i * 4_167)
        assert loop.captions() == ("gesture: GRAB 0.90 (s1)", "command: fetch tool 2 -> s1",
                                   "cobot: moving: fetch tool 2 -> s1")
        frames = len(cell.recorder.frames)
        frame = np.asarray(cell.recorder.frames[-1])
        band, scene = frame[:10, 200:], frame[-60:, :]
        assert (band == (20, 23, 28)).all(axis=-1).mean() > 0.9  # the label band, text only on its left
        assert (frame[:44, :120] > 200).any(axis=-1).any()  # light text on it
        assert not (scene == (20, 23, 28)).all(axis=-1).any()  # and the cell below, untouched
    finally:
        cell.close()
    assert Image.open(tmp_path / "cell.gif").n_frames == frames
