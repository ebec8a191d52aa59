# run_logger defaults; the runner sets course, out_file and meta_json for each run.
run_logger:
  ros__parameters:
    use_sim_time: true
    course: ''
    out_file: ''
    duration_s: 0.0          # 0: the course's duration_s
    linger_s: 1.0            # sim time recorded after completion [s]
    meta_json: '{}'
    exit_when_done: true
    left_joint: left_wheel_joint
    right_joint: right_wheel_joint
    use_stamped: true          # cmd_vel is TwistStamped (the runner passes the controller's choice)
