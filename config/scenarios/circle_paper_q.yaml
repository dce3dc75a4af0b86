# Scenario 'paper_q' on the circle: the default scenario (config/wmr.yaml: the wet patch with
# 30 % traction loss and a 0.2 s skid gain, and the 1 N m, 0.2 Hz wheel-torque sinusoid) with
# the paper's own state weight: the upper-left 4x4 block of its printed 5x5 Q (section IV),
# eigenvalues 1.71, 3.98, 40.2, 42.1 (positive definite); R = I as in the paper.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -2.1, 0.0]
    slip:
      patch:
        enabled: true
        x: [1.0, 3.0]
        y: [-1.0, 1.0]
        ratio: 0.3
        lateral_gain: 0.2
    disturbance:
      sinusoid: {amplitude: [1.0, -1.0], frequency_hz: 0.2, phase: [0.0, 0.5]}

trajectory:
  ros__parameters:
    use_sim_time: true
    type: circle
    speed: 0.5
    circle: {center: [0.0, 0.0], radius: 2.0, start_angle: -1.5707963267948966}

controller:
  ros__parameters:
    use_sim_time: true
    method: dob_adp
    encoder_speed_sigma: 0.05    # as config/wmr.yaml (the wheel-spin guard's noise allowance)
    critic:
      Q: [40.0, 2.0, -4.0, 4.0,
          2.0, 40.0, 4.0, -6.0,
          -4.0, 4.0, 4.0, 0.0,
          4.0, -6.0, 0.0, 4.0]
      R: [1.0, 0.0, 0.0, 1.0]

simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s: [60.0, 120.0]
