# Defaults of the fuzzy_controller node; every key is a field of ControllerConfig (agv_fuzzy.controller).
fuzzy_controller:
  ros__parameters:
    rate_hz: 20.0
    use_stamped: false
    line_input: chord       # or pose (line/pose: the fitted line at base_link)
    top_speed_mps: 2.2
    max_yaw_rate_rps: 1.2
    track_m: 0.9
    max_accel_mps2: 1.0
    lookahead_m: 1.0          # agv_eval courses: 1.5 weaves out of hairpins and 45-degree corners
    rate_filter_tau_s: 0.2
    pose_timeout_s: 0.5
    sonar_timeout_s: 1.0
    lost_speed_fraction: 0.2
    blind_speed_mps: 0.42
    lost_timeout_s: 3.0
    stop_distance_m: 0.5      # 0.8 froze the cart beside a barrel 0.6 m from its body (obstacle_curve)
    ahead_distance_m: 2.5     # 3.0 took barrels outside a curve for obstacles ahead
    side_distance_m: 1.5
    hysteresis_m: 0.3
    sharp_curve_angle_rad: 0.35   # the slow sharp-curve engine takes over earlier in corners
    curve_hysteresis_rad: 0.1
    center_half_angle_rad: 0.25
    # The names and mounting yaws agv_sonar's sonar_driver.yaml publishes (left to right).
    sonar_names: [left_corner, left_front, center_left, center_right, right_front, right_corner]
    sonar_yaws_rad: [1.0472, 0.3491, 0.0, 0.0, -0.3491, -1.0472]
    rules_dir: ''
    line_rules: line_following.rules.yaml
    curve_rules: sharp_curve.rules.yaml
    obstacle_rules: obstacle_avoidance.rules.yaml
    diagnostics_period_s: 1.0
