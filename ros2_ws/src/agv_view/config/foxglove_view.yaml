# foxglove_view defaults (docs/architecture.md; README "Live view"). Serves the Foxglove WebSocket
# protocol on ws://127.0.0.1:8765; open it in the Foxglove app (Open connection, Foxglove
# WebSocket) and import config/agv_view.layout.json from this share directory.
# Geometry defaults are the stack's own: the sonar layout (agv_sonar), the camera model
# (agv_sim camera_sim.yaml), the cart body (docs/architecture.md "Cart geometry").
foxglove_view:
  ros__parameters:
    host: 127.0.0.1
    port: 8765                 # 0: any free port (tests)
    use_stamped: true          # cmd_vel is TwistStamped (false: Twist), as the controller publishes it
    course: ''                 # the run's course (curved, or a course file): line, lane, obstacles, errors
    scene_period_s: 0.1        # footprint, sonar cones, tracker points [s of wall time]
    course_period_s: 1.0       # the course scene again, for clients that join late
    image_format: jpeg         # jpeg (CompressedImage) or raw (RawImage)
    jpeg_quality: 80
    image_max_rate_hz: 15.0    # camera_sim renders 30 Hz; every other frame is plenty to watch
    sonar_names: [left_corner, left_front, center_left, center_right, right_front, right_corner]
    sonar_fov_rad: 0.5236      # 30 degree cones
    sonar_max_range_m: 10.7    # the cone drawn (faint) for no echo
    camera_focal_px: 500.0
    camera_cx_px: 319.5
    camera_cy_px: 239.5
    window_width_px: 160       # line_tracker window_width_px / window_height_px
    window_height_px: 40
    supervisor_status: supervisor
