# Scenario 'combined' on the circle: patch with skid + lateral skid + torque disturbance + payload.
# Keys not given take the parameter defaults (the same for the nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -2.1, 0.0]
    payload: {mass: 3.0, inertia: 1.2}
    slip:
      lateral_gain: 0.1
      patch:
        enabled: true
        x: [1.0, 3.0]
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
