"""Redraw docs/images/closed-loop.png: the rerun viewer on a closed-loop run, headless.

    .venv/bin/workbench run scenarios/ship_tracking.toml --duration 30 \
        --set antenna.start_on_target=true --out logs/track.mcap
    .venv/bin/workbench view logs/track.mcap --save logs/track.rrd
    .venv/bin/python docs/images/screenshot.py logs/track.rrd docs/images/closed-loop.png

The recording is `workbench view`'s; the layout is a focused one for a picture (the 3D view, the
pointing error against the 0.2°/0.5° limits on a tracking-scale axis, the joint angles and the
torques), written as a blueprint file next to the recording. Needs Debian's xvfb and
mesa-vulkan-drivers (the viewer renders on the CPU).
"""

import subprocess
import sys
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
from PIL import Image

from workbench import AXES
from workbench.io.viewer import APP_ID, LIMITS_DEG, _limit_path, _signal_path


def main(rrd: str, png: str) -> None:
    root = f"/run/{Path(rrd).stem}"
    series = rrb.TimeSeriesView

    def view(name, paths, **kw):
        return series(name=name, origin="/", contents=paths,
                      plot_legend=rrb.PlotLegend(corner="LeftTop"), **kw)

    pointing = view("pointing error [deg]", [_signal_path(root, "/pointing", "error_deg")]
                    + [_limit_path(x) for x in LIMITS_DEG],
                    axis_y=rrb.ScalarAxis(range=(0.0, 0.6)))
    joints = rrb.Horizontal(*[view(f"{a} angle [deg]", [_signal_path(root, "/joints", f"q_{a}"),
                                                        _signal_path(root, "/joints/command",
                                                                     f"q_{a}")]) for a in AXES])
    torque = view("torque [N·m]", [_signal_path(root, "/joints", f"tau_{a}") for a in AXES])
    view3d = rrb.Spatial3DView(
        name="antenna (world ENU)", origin="/", contents=[f"+ {root}/world/**"],
        eye_controls=rrb.EyeControls3D(position=(-2.3, 1.5, 1.7), look_target=(0.1, -0.2, 0.45),
                                       eye_up=(0, 0, 1)),
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.5))
    blueprint = rrb.Blueprint(
        rrb.Horizontal(view3d, rrb.Vertical(pointing, joints, torque), column_shares=[0.42, 0.58]),
        rrb.TimePanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"))
    rbl = Path(rrd).with_suffix(".rbl")
    blueprint.save(APP_ID, str(rbl))
    shot = Path(png).with_suffix(".full.png")
    rerun = Path(sys.executable).parent / "rerun"
    subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 2600x1500x24", str(rerun), rrd, str(rbl),
                    "--window-size", "2400x1400", "--screenshot-to", str(shot)], check=True,
                   capture_output=True, timeout=600)
    image = Image.open(shot).convert("RGB").resize((1400, 817), Image.LANCZOS)
    image.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
    shot.unlink()
    print(f"wrote {png} ({Path(png).stat().st_size // 1000} kB)")


if __name__ == "__main__":
    rr.init(APP_ID)
    main(*sys.argv[1:3])
