"""Camera images for Foxglove's Image panel, and the tracker's windows drawn over them.

An image arrives as the fields of a sensor_msgs/Image (encoding, size, step, bytes) and leaves as a
JPEG ``CompressedImage`` (about a tenth of the bytes of a 640x480 frame) or a ``RawImage``. The
windows are ``ImageAnnotations``: each window ground point of ``line/points`` projected into the
image through the camera model (``agv_sim.camera.PinholeCamera``), with a box of the tracker's
window size around it, so the raw camera image shows what the tracker saw.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from foxglove.messages import (
    CameraCalibration,
    CircleAnnotation,
    Color,
    CompressedImage,
    ImageAnnotations,
    Point2,
    PointsAnnotation,
    PointsAnnotationType,
    RawImage,
    TextAnnotation,
)
from numpy.typing import ArrayLike, NDArray

from agv_sim.camera import PinholeCamera
from agv_view.errors import ViewError
from agv_view.scene import timestamp

__all__ = ['camera_calibration', 'image_message', 'to_array', 'window_annotations']

_CHANNELS = {'mono8': 1, 'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4}
WINDOW_COLOUR = Color(r=0.0, g=1.0, b=0.3, a=1.0)
CENTROID_COLOUR = Color(r=1.0, g=1.0, b=0.0, a=1.0)


def to_array(encoding: str, width: int, height: int, step: int, data: bytes) -> NDArray[np.uint8]:
    """The image as an (H, W) or (H, W, C) uint8 array; ViewError for what it cannot read."""
    channels = _CHANNELS.get(encoding)
    if channels is None:
        msg = f'unsupported image encoding {encoding!r} (known: {sorted(_CHANNELS)})'
        raise ViewError(msg)
    if step < width * channels or len(data) < step * height:
        msg = f'{encoding} image {width}x{height}: step {step} and {len(data)} bytes do not fit'
        raise ViewError(msg)
    rows = np.frombuffer(data, dtype=np.uint8, count=step * height).reshape(height, step)
    img = rows[:, : width * channels]
    return img.reshape(height, width) if channels == 1 else img.reshape(height, width, channels)


def image_message(
    encoding: str,
    width: int,
    height: int,
    step: int,
    data: bytes,
    frame_id: str,
    stamp_ns: int,
    fmt: str = 'jpeg',
    quality: int = 80,
) -> CompressedImage | RawImage:
    """A Foxglove image of a sensor_msgs/Image's fields: JPEG (``fmt='jpeg'``) or raw."""
    img: np.ndarray = to_array(encoding, width, height, step, data)  # cvtColor: another dtype
    ts = timestamp(stamp_ns)
    if fmt == 'raw':
        return RawImage(
            timestamp=ts,
            frame_id=frame_id,
            width=width,
            height=height,
            encoding=encoding,
            step=width * _CHANNELS[encoding],
            data=np.ascontiguousarray(img).tobytes(),
        )
    if fmt != 'jpeg':
        msg = f"image format must be 'jpeg' or 'raw', got {fmt!r}"
        raise ViewError(msg)
    if encoding == 'rgb8':
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    elif encoding == 'rgba8':
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGR)
    elif encoding == 'bgra8':
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    ok, buf = cv2.imencode('.jpg', np.ascontiguousarray(img), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        msg = f'JPEG encoding of a {encoding} {width}x{height} image failed'
        raise ViewError(msg)
    return CompressedImage(timestamp=ts, frame_id=frame_id, data=buf.tobytes(), format='jpeg')


def camera_calibration(
    camera: PinholeCamera, width: int, height: int, frame_id: str, stamp_ns: int
) -> CameraCalibration:
    """The camera model's intrinsics for an image of ``width`` x ``height``, with no distortion:
    the Image panel draws the 3D scene over the image with it, the 3D panel the camera."""
    k = [float(v) for v in camera.K.ravel()]
    p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0]
    return CameraCalibration(
        timestamp=timestamp(stamp_ns),
        frame_id=frame_id,
        width=width,
        height=height,
        distortion_model='plumb_bob',
        D=[0.0] * 5,
        K=k,
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=p,
    )


def window_annotations(
    camera: PinholeCamera,
    points_base: ArrayLike,
    window_w_px: int,
    window_h_px: int,
    stamp_ns: int,
) -> ImageAnnotations:
    """The tracker's windows on the image: a box of the window size centred on each window ground
    point (base_link, (N, 3)) projected through ``camera``, its centroid, and its number (0 the
    nearest)."""
    p = np.asarray(points_base, dtype=float).reshape(-1, 3)
    ts = timestamp(stamp_ns)
    uv, _ = camera.project(p) if len(p) else (np.zeros((0, 2)), None)
    boxes, circles, texts = [], [], []
    hw, hh = window_w_px / 2.0, window_h_px / 2.0
    for i, (u, v) in enumerate(uv):
        if not (math.isfinite(u) and math.isfinite(v)):
            continue
        corners = [(u - hw, v - hh), (u + hw, v - hh), (u + hw, v + hh), (u - hw, v + hh)]
        boxes.append(
            PointsAnnotation(
                timestamp=ts,
                type=PointsAnnotationType.LineLoop,
                points=[Point2(x=float(a), y=float(b)) for a, b in corners],
                outline_color=WINDOW_COLOUR,
                thickness=2.0,
            )
        )
        circles.append(
            CircleAnnotation(
                timestamp=ts,
                position=Point2(x=float(u), y=float(v)),
                diameter=8.0,
                thickness=2.0,
                outline_color=CENTROID_COLOUR,
            )
        )
        texts.append(
            TextAnnotation(
                timestamp=ts,
                position=Point2(x=float(u - hw), y=float(v - hh - 4.0)),
                text=f'window {i}',
                font_size=12.0,
                text_color=WINDOW_COLOUR,
            )
        )
    return ImageAnnotations(timestamp=ts, points=boxes, circles=circles, texts=texts)
