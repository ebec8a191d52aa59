# Defaults of the pid_follower node; every key is a field of PidFollowerConfig (agv_baselines.pid_follower).
# The keys shared with fuzzy_controller mean the same there (agv_baselines.base.CommonConfig).
pid_follower:
  ros__parameters:
    rate_hz: 20.0
    use_stamped: false
    line_input: chord       # or pose (line/pose: the fitted line at base_link)
    top_speed_mps: 2.2
    max_yaw_rate_rps: 1.2
    track_m: 0.9
    max_accel_mps2: 1.0
    max_lateral_accel_mps2: 1.0
    error_speed_scale_m: 1.0
    pose_timeout_s: 0.5
    sonar_timeout_s: 1.0
    lost_speed_fraction: 0.2
    blind_speed_mps: 0.42
    lost_timeout_s: 3.0
    stop_distance_m: 0.8
    brake_decel_mps2: 0.9     # speed capped to stop before stop_distance_m from the nearest echo
    # The names agv_sonar's sonar_driver.yaml publishes (left to right).
    sonar_names: [left_corner, left_front, center_left, center_right, right_front, right_corner]
    diagnostics_period_s: 1.0
    # steering law
    lookahead_m: 1.5
    kp_rps_per_m: 0.8
    ki_rps_per_m_s: 0.05
    kd_rps_per_mps: 0.3
    derivative_tau_s: 0.2
    integral_limit_m_s: 2.0
