# cart_sim parameters. Cart and motor values are estimates for a 300 kg golf cart converted to
# differential drive (docs/simulator.md says where each comes from).
cart_sim:
  ros__parameters:
    world: ''                 # empty: the packaged straight.world.yaml
    clock_period_s: 0.02
    ground_truth_rate_hz: 50.0
    real_time_factor: 0.0     # 0: as fast as possible
    port_file: ''
    sim:
      servo_rate_hz: 1000.0
      galil_port: 0           # 0: pick a free port (logged, and written to port_file if set)
      cart:
        mass_kg: 300.0
        yaw_inertia_kgm2: 180.0
        wheel_inertia_kgm2: 0.26
        gear_ratio: 20.0
        gear_efficiency: 0.95
        encoder_counts_per_rev: 4000
        rolling_resistance: 0.015
        yaw_scrub_nms: 60.0
        motor:
          kt_nm_per_a: 0.1
          resistance_ohm: 0.05
          bus_voltage_v: 48.0
          amp_gain_a_per_v: 6.0
          peak_current_a: 60.0
          rotor_inertia_kgm2: 0.0005
          viscous_nms: 0.0001
          coulomb_nm: 0.05
