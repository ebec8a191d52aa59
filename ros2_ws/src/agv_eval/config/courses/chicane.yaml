# A chicane on an arc: barrels alternately outside and inside the line, 0.8-1.0 m from it.
name: chicane
description: >
  A 90 degree left arc of 12 m radius with three barrels 30 degrees (6.3 m) apart, alternately
  0.8-1.0 m outside and inside the line; the cart must weave between them without contact and
  stay on the line otherwise.
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
terrain: {type: flat}
line:
  width_m: 0.076
  style: bright
  segments: [{straight: 6.0}, {arc: {radius: 12.0, angle_deg: 90}}, {straight: 8.0}]
obstacles:
  # Arc centre (6, 12); each at its angle round the arc, outside (radius 12 + d) or inside.
  - {type: cylinder, x: 9.339, y: -0.460, radius: 0.3, height: 1.0}  # 15 deg, 0.9 m outside
  - {type: cylinder, x: 13.920, y: 4.080, radius: 0.3, height: 1.0}  # 45 deg, 0.8 m inside
  - {type: cylinder, x: 18.557, y: 8.635, radius: 0.3, height: 1.0}  # 75 deg, 1.0 m outside
lane: {half_width_m: 1.5}
noise:
  camera: {noise_std: 3.0}
  sonar: {noise_frac: 0.01, miss_prob: 0.02}
speed_limit_mps: 1.6
duration_s: 45.0
success: {max_cross_track_m: 1.0}
