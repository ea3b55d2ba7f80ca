"""Makes docs/images/rendered-frame-spiral.png: the tracking camera's view of the fuzzy-critic spiral flight.

Run from the repository root: ``python docs/images/make_rendered_frame.py`` (headless: EGL, see
docs/watching.md). The frame is the one at t = 3 s of a 4 s flight of the paper's spiral, 640 x 360.
"""

from pathlib import Path

from PIL import Image

from sims.output.render import render_frames
from sims.experiments.paper import SpiralConfig, run_spiral

OUTPUT = Path(__file__).resolve().parent / "rendered-frame-spiral.png"
FRAME_TIME = 3.0  # s


def main() -> None:
    result = run_spiral(SpiralConfig(duration=4.0))
    times, frames = render_frames(result, fps=10, width=640, height=360)
    index = int(abs(times - FRAME_TIME).argmin())
    Image.fromarray(frames[index]).save(OUTPUT, optimize=True)
    print(f"wrote {OUTPUT} (t = {times[index]:.2f} s)")


if __name__ == "__main__":
    main()
