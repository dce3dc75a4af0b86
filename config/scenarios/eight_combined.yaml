# Scenario 'combined' on the figure-eight: patch with skid + lateral skid + torque disturbance + payload.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -0.1, 0.6435]
    payload: {mass: 3.0, inertia: 1.2}
    slip:
      lateral_gain: 0.1
      patch:
        enabled: true
        x: [0.8, 2.6]
        y: [-1.0, 1.0]
        ratio: 0.3
        lateral_gain: 0.2
    disturbance:
      step: {time_s: 20.0, value: [1.5, -0.5]}
      sinusoid: {amplitude: [1.0, -1.0], frequency_hz: 0.2, phase: [0.0, 0.5]}
      noise: {rms: 0.3, bandwidth_hz: 2.0, components: 16, seed: 7}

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
