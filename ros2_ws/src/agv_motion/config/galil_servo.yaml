# galil_servo parameters (every one is declared with its description and range: see
# docs/architecture.md). For a real cart set servo.url to the controller: socket://<ip>:23 for a
# Galil on Ethernet, or /dev/ttyS0 (with servo.baudrate) on RS-232.
galil_servo:
  ros__parameters:
    use_stamped: true
    odom_frame: odom
    base_frame: base_link
    left_joint: left_wheel_joint
    right_joint: right_wheel_joint
    servo:
      url: socket://127.0.0.1:23
      baudrate: 115200
      invert_left: false
      invert_right: false
      kp: 100.0          # tuned on the simulated cart by `step_response --tune`
      ki: 0.5
      kd: 1600.0
      torque_limit_v: 9.998
      cmd_timeout_s: 0.25     # emergency stop without cmd_vel; also the controller watchdog's
      feedback_rate_hz: 50.0
      reply_timeout_s: 0.5
      reconnect_min_s: 0.25
      reconnect_max_s: 8.0
      log_throttle_s: 10.0
      kinematics:
        encoder_counts_per_rev: 4000
        gear_ratio: 20.0
      limits:
        max_linear_mps: 2.2
        max_reverse_mps: 0.3     # no rear sensors: back up slowly
        max_angular_rps: 2.0
        max_wheel_rps: 10.0
        max_accel_rps2: 4.0    # AC/DC; above about 4.5 one wheel braking while the other speeds up
                               # asks more than the amplifiers' peak current (docs/simulator.md)
        estop_decel_rps2: 12.0   # emergency stops; the amplifiers allow about 14 braking straight
