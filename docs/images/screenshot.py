"""Redraw docs/images/closed-loop.png: the rerun viewer on a closed-loop run, headless.

    .venv/bin/workbench run scenarios/ship_tracking.toml --duration 30 --out logs/track.mcap
    xvfb-run -a -s "-screen 0 2600x1500x24" .venv/bin/python docs/images/screenshot.py \
        logs/track.mcap docs/images/closed-loop.png

The picture is what a user gets: `workbench view`'s recording and layout, unchanged, in the real
viewer, with the time cursor moved (as `workbench view` moves it) into the tracking phase, a few
seconds after acquisition, where the dish holds the line of sight. Needs Debian's xvfb and
mesa-vulkan-drivers (the viewer renders on the CPU).
"""

import sys
import tempfile
import time
import warnings
from pathlib import Path

import rerun as rr
from PIL import Image

from workbench.io.log import read_log
from workbench.io.viewer import TIMELINE, _viewer_executable, main, tracking_view

SETTLE_S = 5.0
"""How far into the tracking phase the picture is taken [s]."""


def shoot(log: str, png: str, size=(2400, 1400), width=1400) -> None:
    span = tracking_view([read_log(log)])[1]
    if span is None:
        raise SystemExit(f"{log}: the run never acquired; nothing to show")
    with tempfile.TemporaryDirectory() as tmp:
        rrd, full = Path(tmp) / f"{Path(log).stem}.rrd", Path(tmp) / "full.png"
        main([log], save=str(rrd), spawn=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the viewer client is marked experimental
            viewer = rr.Viewer.spawn(port=9877, executable_path=_viewer_executable(),
                                     extra_args=["--window-size", f"{size[0]}x{size[1]}"])
            viewer.open(str(rrd))
            time.sleep(10)  # the file loads
            viewer.set_time(TIMELINE, duration=span[0] * 1e-9 + SETTLE_S, play_state="paused")
            time.sleep(3)
            viewer.save_screenshot(str(full))
            viewer.quit()
        image = Image.open(full).convert("RGB")
        image = image.resize((width, round(width * image.height / image.width)), Image.LANCZOS)
        image.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
    print(f"wrote {png} ({Path(png).stat().st_size // 1000} kB)")


if __name__ == "__main__":
    shoot(sys.argv[1], sys.argv[2])
