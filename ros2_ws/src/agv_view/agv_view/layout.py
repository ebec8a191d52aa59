"""The Foxglove layout shipped with the view (``config/agv_view.layout.json``), built with
foxglove-sdk's layout types so it names exactly the channels the node serves.

``python -m agv_view.layout [FILE]`` writes it (to stdout without FILE); a test checks that the
shipped file is what this module builds. Import it in the Foxglove app: Layouts, Import from file.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

__all__ = ['CHANNELS', 'build_layout', 'layout_json', 'main']

# The node's channels: topic -> schema name (protobuf, or the JSON schema's name for /plot/*).
CHANNELS = {
    '/tf': 'foxglove.FrameTransforms',
    '/scene/course': 'foxglove.SceneUpdate',
    '/scene/cart': 'foxglove.SceneUpdate',
    '/pose/ground_truth': 'foxglove.PoseInFrame',
    '/pose/odom': 'foxglove.PoseInFrame',
    '/camera/image': 'foxglove.CompressedImage',
    '/camera/windows': 'foxglove.ImageAnnotations',
    '/camera/calibration': 'foxglove.CameraCalibration',
    '/camera/debug_image': 'foxglove.CompressedImage',
    '/plot/errors': 'agv_view.TrackingErrors',
    '/plot/wheels': 'agv_view.WheelSpeeds',
    '/plot/cmd_vel': 'agv_view.Command',
    '/plot/supervisor': 'agv_view.Supervisor',
    '/plot/line': 'agv_view.LinePose',
    '/plot/sonar': 'agv_view.SonarRanges',
}


def _plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=value, label=label, timestamp_method='receiveTime')
                for value, label in series
            ],
        ),
    )


def build_layout() -> fl.Layout:
    """3D scene and camera side by side over four plots: cross-track, heading error, wheel
    speeds and the supervisor's class."""
    scene = fl.ThreeDeePanel(
        title='scene',
        config=fl.ThreeDeeConfig(
            follow_tf='base_link',
            follow_mode='follow-position',
            camera_state=fl.ThreeDeeCameraState(distance=18.0, phi=50.0, perspective=True),
            layers={'grid': fl.BaseRendererGridLayerSettings()},
            topics={
                '/scene/course': fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                '/scene/cart': fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                '/pose/ground_truth': fl.BaseRendererPoseTopicSettings(
                    visible=True, type='arrow', color='#3080ff'
                ),
                '/pose/odom': fl.BaseRendererPoseTopicSettings(
                    visible=True, type='arrow', color='#ff8030'
                ),
            },
        ),
    )
    image = fl.ImagePanel(
        title='camera and tracker windows',
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic='/camera/image',
                calibration_topic='/camera/calibration',
                annotations={'/camera/windows': fl.ImageAnnotationSettings(visible=True)},
            ),
        ),
    )
    plots = [
        _plot('cross-track error [m]', [('/plot/errors.cross_track_m', 'cross-track [m]')]),
        _plot('heading error [deg]', [('/plot/errors.heading_error_deg', 'heading error [deg]')]),
        _plot(
            'wheel speeds [m/s]',
            [('/plot/wheels.left_mps', 'left [m/s]'), ('/plot/wheels.right_mps', 'right [m/s]')],
        ),
        _plot(
            'supervisor class',
            [
                ('/plot/supervisor.class_index', 'class (0 starting .. 7 line_clear)'),
                ('/plot/supervisor.membership_obstacle', 'obstacle membership'),
                ('/plot/supervisor.membership_curve', 'curve membership'),
            ],
        ),
    ]
    return fl.Layout(
        content=fl.SplitContainer(
            direction='column',
            items=[
                fl.SplitItem(
                    proportion=2,
                    content=fl.SplitContainer(
                        direction='row',
                        items=[
                            fl.SplitItem(proportion=3, content=scene),
                            fl.SplitItem(proportion=2, content=image),
                        ],
                    ),
                ),
                fl.SplitItem(
                    proportion=1,
                    content=fl.SplitContainer(
                        direction='row', items=[fl.SplitItem(content=p) for p in plots]
                    ),
                ),
            ],
        ),
    )


def layout_json() -> str:
    """The layout as the shipped file holds it: indented JSON, one trailing newline."""
    doc: Any = json.loads(build_layout().to_json())
    return json.dumps(doc, indent=2, sort_keys=True) + '\n'


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    text = layout_json()
    if args:
        Path(args[0]).write_text(text, encoding='utf-8')
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
