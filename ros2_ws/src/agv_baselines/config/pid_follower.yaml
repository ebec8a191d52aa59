# Defaults of the pid_follower node; every key is a field of PidFollowerConfig (agv_baselines.pid_follower).
# The keys shared with fuzzy_controller mean the same there (agv_follower.config.FollowerConfig).
pid_follower:
  ros__parameters:
    rate_hz: 20.0
    use_stamped: true
    line_input: chord       # or pose (line/pose: the fitted line at base_link)
    top_speed_mps: 2.2
    max_yaw_rate_rps: 1.2
    max_accel_mps2: 1.0
    max_lateral_accel_mps2: 1.0
    error_speed_scale_m: 1.0
    pose_timeout_s: 0.5
    sonar_timeout_s: 1.0
    lost_speed_fraction: 0.2
    blind_speed_mps: 0.42
    lost_timeout_s: 3.0
    stop_distance_m: 0.8
    brake_decel_mps2: 0.9     # speed capped to stop stop_distance_m before an echo in the path
    rate_filter_tau_s: 0.2
    contact_stop_m: 0.8       # any echo this near stops it: a baseline does not steer round
    path_margin_m: 0.1
    stop_wait_s: 2.0
    back_off_mps: 0.2
    back_off_clear_m: 0.5
    back_off_max_m: 1.0
    obstacle_near_m: 1.0
    obstacle_far_m: 3.0
    curve_angle_low_rad: 0.25
    curve_angle_high_rad: 0.45
    # The names sonar_driver publishes; their mounts default to the cart's URDF (agv_description).
    sonar_names: [left_corner, left_front, center_left, center_right, right_front, right_corner]
    sonar_fov_rad: 0.5236
    diagnostics_period_s: 1.0
    # steering law
    lookahead_m: 1.5
    kp_rps_per_m: 0.8
    ki_rps_per_m_s: 0.05
    kd_rps_per_mps: 0.3
    derivative_tau_s: 0.2
    integral_limit_m_s: 2.0
