# line_tracker defaults (docs/vision.md). Windows: near at row 400 (about 1.27 m ahead of
# base_link), then rows 290 (1.73 m) and 180 (2.41 m), where the 7.6 cm line is 23, 20 and 16 px wide.
line_tracker:
  ros__parameters:
    calibration_file: ''      # empty: agv_vision/config/sim_camera.calibration.yaml
    window_rows_px: [400, 290, 180]
    window_width_px: 160
    window_height_px: 40
    style: bright             # the eval runner sets it (and line_width_m) from the course
    line_width_m: 0.076
    min_contrast: 12.0        # [grey] line over the local ground (top-hat), at least
    contrast_fraction: 0.25   # threshold at this share of the window's peak contrast
    min_area_px: 20
    min_height_fraction: 0.75
    gated_height_fraction: 0.2
    min_width_ratio: 0.5
    max_width_ratio: 1.8
    gate_m: 0.12
    gate_angle_deg: 10.0
    max_curvature_1pm: 0.6
    bridge_m: 0.8             # gaps in the paint bridged by the memory, at most [m of travel]
    memory_m: 1.5
    centroid_sigma_px: 0.5
    ground_z_m: 0.0
    publish_debug_image: false
