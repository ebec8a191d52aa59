# sonar_driver defaults. Six transducers, left to right; where they sit (the bumper, the corners,
# 0.5 m up, looking +-60, +-20 and 0 degrees out) is the cart's URDF (agv_description), published
# on /tf_static, the frames sonar_<name>_link these Range messages carry.
sonar_driver:
  ros__parameters:
    port_url: socket://127.0.0.1:5760   # sonar_sim; on the cart: /dev/ttyUSB0
    baud: 9600
    names: [left_corner, left_front, center_left, center_right, right_front, right_corner]
    ids: [0, 1, 2, 3, 4, 5]
    field_of_view_rad: 0.5236        # 30 degree cone, Polaroid 600-series transducer
    min_range_m: 0.15                # Polaroid 6500 ranging module
    max_range_m: 10.7
    temperature_c: 20.0
    poll_period_s: 0.01
    stale_after_s: 1.0               # each transducer reports at 16/6 = 2.67 Hz (every 0.375 s)
    stall_timeout_s: 1.0
    backoff_initial_s: 0.1
    backoff_max_s: 5.0
    backoff_factor: 2.0
    resync_after: 4
    diagnostics_period_s: 1.0
