"""``calibrate``: fit a calibration file from a correspondences file and print the residuals.

    calibrate rig.correspondences.yaml camera.calibration.yaml [--model projective]
              [--image-size 640 480] [--max-loo-error 0.05]

Models: ``projective`` (default, the DLT camera matrix), ``affine`` (the paper's eq. 1-2, 15-18),
and their fixed-Zg variants ``homography`` and ``affine_fixed_z`` for a control field on one plane.
Besides each point's residual it prints the leave-one-out ground error: each control point mapped
to the ground by a fit of all the others, the error a point the fit has not seen gets. A set whose
worst leave-one-out error exceeds ``--max-loo-error`` [m] is refused and nothing is written.
Exit status 2 with one line of reason for an unusable input (a degenerate set says why).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys

import numpy as np

from agv_vision.calibration import (
    MODELS,
    fit,
    leave_one_out,
    load_correspondences,
    save_calibration,
)
from agv_vision.errors import CalibrationError

__all__ = ['main']


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='calibrate', description=__doc__.split('\n')[0])
    ap.add_argument('correspondences', help='YAML: points: [{ground: [x, y, z], image: [u, v]}]')
    ap.add_argument('calibration', help='calibration YAML to write')
    ap.add_argument('--model', default='projective', choices=MODELS)
    ap.add_argument('--image-size', type=int, nargs=2, metavar=('W', 'H'), default=None)
    ap.add_argument(
        '--max-loo-error',
        type=float,
        default=0.05,
        metavar='M',
        help='refuse a set whose worst leave-one-out ground error exceeds this [m] (0.05)',
    )
    a = ap.parse_args(argv)
    try:
        corr = load_correspondences(a.correspondences)
        cal = fit(corr.ground, corr.image, a.model)
        loo = leave_one_out(corr.ground, corr.image, a.model)
    except CalibrationError as err:
        print(f'calibrate: {err}', file=sys.stderr)
        return 2
    print(f'{"#":>3} {"Xg":>7} {"Yg":>7} {"Zg":>6} {"u":>8} {"v":>8} {"residual":>9} {"LOO":>8}')
    rows = zip(corr.ground, corr.image, cal.residuals_px, loo, strict=True)
    for k, (g, uv, r, e) in enumerate(rows):
        print(
            f'{k:3d} {g[0]:7.3f} {g[1]:7.3f} {g[2]:6.3f} {uv[0]:8.2f} {uv[1]:8.2f} '
            f'{r:6.3f} px {e * 100:6.2f} cm'
        )
    worst = float(np.max(loo)) if np.isfinite(loo).all() else math.inf
    quality = (
        f'leave-one-out ground error median {np.nanmedian(loo) * 100:.2f} cm, '
        f'max {worst * 100:.2f} cm'
        if np.isfinite(loo).any()
        else 'no leave-one-out fit was determined'
    )
    if not worst <= a.max_loo_error:
        print(
            f'calibrate: {cal.summary()}, but {quality} (limit {a.max_loo_error * 100:.1f} cm): '
            'the points do not determine the model well enough; add or spread points. '
            'Nothing written.',
            file=sys.stderr,
        )
        return 2
    try:
        if a.image_size:
            cal = dataclasses.replace(cal, image_size=(a.image_size[0], a.image_size[1]))
        save_calibration(cal, a.calibration, f'calibrate --model {a.model} {a.correspondences}')
    except CalibrationError as err:
        print(f'calibrate: {err}', file=sys.stderr)
        return 2
    print(f'{cal.summary()}; {quality}; wrote {a.calibration}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
