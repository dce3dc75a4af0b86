# Scenario 'payload_mismatch' on the circle: +30 % body mass and inertia in the plant only.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -2.1, 0.0]
    payload: {mass: 3.0, inertia: 1.2}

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

simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s: [60.0, 120.0]
