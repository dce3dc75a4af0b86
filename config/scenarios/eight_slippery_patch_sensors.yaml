# Scenario 'slippery_patch' on the figure-eight with a real robot's sensors and the estimator:
# a wet strip (30 % traction loss inside); no perfect odom. The plant publishes slip-blind wheel
# odometry, an IMU and 10 Hz localisation fixes of 1 cm that arrive 50 ms late; the estimator
# (DESIGN 16) fuses them into odom for the controller. In the graph: run the estimator node.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -0.1, 0.6435]
    slip:
      patch:
        enabled: true
        x: [0.8, 2.6]
        y: [-1.0, 1.0]
        ratio: 0.3
    sensors:                     # DESIGN 15
      seed: 1
      noise_scale: 1.0
      odom: {publish: false}     # the estimator publishes odom
      imu: {enabled: true}
      wheel_odometry: {enabled: true}
      fix: {enabled: true, rate_hz: 10.0, latency_s: 0.05, position_sigma: 0.01, yaw_sigma: 0.01}

trajectory:
  ros__parameters:
    use_sim_time: true
    type: figure_eight
    speed: 0.5
    figure_eight: {center: [0.0, 0.0], half_length: 2.0, half_width: 1.5}

controller:
  ros__parameters:
    use_sim_time: true
    method: dob_adp
    encoder_speed_sigma: 0.05

estimator:
  ros__parameters:
    use_sim_time: true

simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s: [60.0, 120.0]
    estimator: true
