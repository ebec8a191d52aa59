# Defaults of the fuzzy_controller node; every key is a field of ControllerConfig (agv_fuzzy.controller).
# The keys shared with the baselines mean the same there (agv_follower.config.FollowerConfig).
fuzzy_controller:
  ros__parameters:
    rate_hz: 20.0
    use_stamped: true
    line_input: chord       # or pose (line/pose: the fitted line at base_link)
    top_speed_mps: 2.2
    max_yaw_rate_rps: 1.2
    max_accel_mps2: 1.0
    max_lateral_accel_mps2: 1.0
    error_speed_scale_m: 100.0  # the engines' speed output slows the cart off the line
    brake_decel_mps2: 0.9
    rate_filter_tau_s: 0.2
    pose_timeout_s: 0.5
    sonar_timeout_s: 1.0
    lost_speed_fraction: 0.2
    blind_speed_mps: 0.42
    lost_timeout_s: 3.0
    stop_distance_m: 0.5
    contact_stop_m: 0.15      # the sonars' minimum range: it steers round what it passes
    path_margin_m: 0.1
    stop_wait_s: 2.0
    back_off_mps: 0.2
    back_off_clear_m: 0.5
    back_off_max_m: 1.0
    # The supervisor's class memberships (the tuned design sets them: fuzzy_design.yaml).
    obstacle_near_m: 1.0
    obstacle_far_m: 3.0
    curve_angle_low_rad: 0.5
    curve_angle_high_rad: 0.7
    # The names sonar_driver publishes; their mounts default to the cart's URDF (agv_description).
    sonar_names: [left_corner, left_front, center_left, center_right, right_front, right_corner]
    sonar_fov_rad: 0.5236
    diagnostics_period_s: 1.0
    # steering law
    lookahead_m: 1.5
    lookahead_tight_m: 1.5        # the look-ahead on tight curves (python -m agv_fuzzy.design sets these)
    lookahead_kappa_low_1pm: 0.15 # up to this |curvature| the look-ahead is lookahead_m
    lookahead_kappa_high_1pm: 0.3 # from this on it is lookahead_tight_m
    arc_kappa_low_1pm: 0.3        # the error on the windows' arc up to this |curvature|,
    arc_kappa_high_1pm: 0.45      # on the chord alone from this (a corner's kink reads tight)
    obstacle_corridor_m: 0.6  # echoes farther beside the body ask for no shift
    max_shift_m: 0.6          # a body 1.2 m wide stays 0.3 m inside a 1.5 m lane
    shift_latch_m: 3.5        # nearer echoes place obstacles, held (once confirmed) until passed
    sighting_gate_m: 0.6      # an echo this near a remembered obstacle is that obstacle
    shift_ramp_m: 3.0         # the planned offset ramps in and out over this travel
    obstacle_radius_m: 0.3    # obstacles are fitted as circles of this radius
    shift_margin_m: 0.2       # held this far before and after the body is abreast
    forget_misses: 2          # readings that looked through an obstacle's place forget it
    forget_margin_m: 0.3      # a reading that far (and 5 %) past its near side looked through
    forget_reach_m: 5.0       # only this near a sonar
    rules_dir: ''
    line_rules: line_following.rules.yaml
    curve_rules: sharp_curve.rules.yaml
    obstacle_rules: obstacle_avoidance.rules.yaml
