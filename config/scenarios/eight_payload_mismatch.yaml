# Scenario 'payload_mismatch' on the figure-eight: +30 % body mass and inertia in the plant only.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -0.1, 0.6435]
    payload: {mass: 3.0, inertia: 1.2}
    # MuJoCo plant only (DESIGN 24): the chassis' roll and pitch inertias with the payload, a flat
    # slab (half its 1.2 kg m^2 about each) on the 2.5 of config/wmr.yaml; MuJoCo refuses a body
    # whose vertical moment (I_G + payload = 5.2) is above their sum (2.5 + 2.5).
    mujoco: {body_inertia: [3.1, 3.1]}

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
