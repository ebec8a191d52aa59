# sonar_sim defaults: the 80C196 board of the paper, six transducers at the poses of the cart's
# URDF (agv_description; transducer index = microcontroller channel id).
sonar_sim:
  ros__parameters:
    use_sim_time: true
    world: ''                        # path to a world YAML (obstacles), e.g. straight.world.yaml
    port: 5760                       # loopback TCP; 0 picks a free port (read back: bound_port)
    pty: false                       # true: also a pseudo-terminal (read back: pty_path)
    frame_mode: single               # single: one 15-byte frame per firing; all: 45 bytes a cycle
    report: distance                 # distance [mm] or time_of_flight [us]
    pulses_per_s: 16.0               # the paper's 16 pulses per second, one transducer each
    firing_order: [0, 3, 1, 4, 2, 5] # never two neighbours in a row
    field_of_view_rad: 0.5236        # 30 degree cone
    rays_per_beam: 9
    min_range_m: 0.15
    max_range_m: 10.7
    noise_frac: 0.01                 # 1 % of the range, one sigma
    miss_prob: 0.02
    temperature_c: 20.0
    processing_s: 0.002
    baud: 9600                       # 15 bytes at 9600 8N1 add 15.6 ms to each frame's age
    seed: 1
    max_extrapolation_s: 0.5
    fault_stall: false
