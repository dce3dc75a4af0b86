# Scenario 'payload_mismatch' on the figure-eight: +30 % body mass and inertia in the plant only.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -0.1, 0.6435]
    payload: {mass: 3.0, inertia: 1.2}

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

simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s: [60.0, 120.0]
