# recorder defaults (docs/bags.md); every key is a field of agv_bag.recorder.RecorderConfig.
recorder:
  ros__parameters:
    output: ''                 # '' = out/bags/run_<UTC time> under the working directory
    storage: mcap              # or sqlite3
    topics: [camera/image_raw, line/pose, line/points, sonar/left_corner, sonar/left_front,
             sonar/center_left, sonar/center_right, sonar/right_front, sonar/right_corner,
             cmd_vel, odom, joint_states, sim/ground_truth, /clock]
    types: ['']                # parallel to topics; '' = the graph's type, else the known table
    sensor_topics: [camera/, sonar/]   # subscribed best effort
    history_depth: 1000        # subscription depth: a slow executor turn loses nothing
    sensor_history_depth: 1000
    queue_size: 2000           # messages waiting for the writer thread; beyond: dropped, counted
    custom_data: ['']          # 'key=value' for metadata.yaml (the runner stores the run here)
    flush_period_s: 1.0        # a hard kill loses at most this much (plus one 1 MiB chunk)
    discovery_period_s: 0.5
    diagnostics_period_s: 1.0
