# camera_sim defaults: the cart's camera (docs/architecture.md "Cart geometry", docs/vision.md).
# f = 500 px on 640x480 at 1.5 m, tilted 45 deg: the ground from 1.0 m to 4.8 m ahead of base_link,
# about 2.1 m wide at the near window (2.2 m/s moves 7 cm per frame at 30 Hz).
camera_sim:
  ros__parameters:
    world: ''                 # empty: agv_sim/config/straight.world.yaml
    use_sim_time: true        # the camera renders on /clock from cart_sim
    rate_hz: 30.0
    width_px: 640
    height_px: 480
    focal_px: 500.0
    cx_px: 319.5
    cy_px: 239.5
    encoding: mono8
    bright_level: 200.0
    dark_level: 60.0
    noise_std: 3.0
    blur_sigma_px: 0.8
    vignetting: 0.25
    brightness_gradient: 0.15
    raster_m: 0.002
    seed: 0
    loss_script: ''           # e.g. 'blank@5-6; occlude@8-9; glare@12-13' [s of sim time]
