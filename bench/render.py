"""Headless frames of a drive: the scene's ``overview`` and ``chase`` cameras to PNG.

Rendering needs an OpenGL context; on a machine without a display set ``MUJOCO_GL=egl``
(or ``osmesa``) before MuJoCo is imported. :func:`render_frames` sets ``egl`` itself when
nothing is set and no display exists.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.scenario import Scenario


def render_frames(
    scenario: Scenario,
    seed: int,
    times_s: Sequence[float],
    out_dir: Path,
    camera: str = "overview",
    size: tuple[int, int] = (480, 640),
) -> list[Path]:
    """Drive ``scenario`` and write one PNG per time in ``times_s`` (s, ascending)."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    import mujoco

    from bench import sim
    from ins.atomic import atomic_write

    times = [float(t) for t in times_s]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)) or not all(
        math.isfinite(t) and t >= 0 for t in times
    ):
        raise ValueError(
            f"times = {times}: expected distinct non-negative finite times in ascending order"
        )
    drive = sim.DriveSim(scenario, seed)
    names = [drive.model.camera(i).name for i in range(drive.model.ncam)]
    if camera not in names:
        raise ValueError(f"camera = {camera!r}: expected one of {', '.join(names)}")
    if times and times[-1] > drive.duration + 1e-9:
        raise ValueError(
            f"--t {times[-1]:g}: after the end of the drive ({drive.duration:.2f} s); expected "
            f"times from 0 to {drive.duration:.2f} s"
        )
    renderer = mujoco.Renderer(drive.model, *size)
    out_dir = Path(out_dir)
    paths = []
    try:
        for t in times:
            if t > drive.time:
                drive.advance(t - drive.time)
            renderer.update_scene(drive.data, camera=camera)
            img = np.asarray(renderer.render())
            path = out_dir / f"frame_{camera}_{t:07.2f}s.png"
            paths.append(Path(atomic_write(path, lambda fh, im=img: _png(fh, im), mode="wb")))
    finally:
        renderer.close()
    return paths


def _png(fh, img: np.ndarray) -> None:  # noqa: ANN001
    import matplotlib.image

    matplotlib.image.imsave(fh, img, format="png")
