plant:
  ros__parameters:
    use_sim_time: false
    integration_rate_hz: 500.0
    lockstep: true
    control_period_s: 0.01
    lockstep_timeout_s: 2.0
    publish_rate_hz: 100.0
    command_timeout_s: 0.1
    max_effort: 40.0
    initial_pose:
    - 0.0
    - -2.1
    - 0.0
    robot.m_G: 10.0
    robot.m_W: 2.0
    robot.I_G: 4.0
    robot.I_W: 0.1
    robot.I_D: 0.05
    robot.a: 0.2
    robot.b: 0.3
    robot.r: 0.15
    payload.mass: 0.0
    payload.inertia: 0.0
    slip.ratio:
    - 0.0
    - 0.0
    slip.lateral_gain: 0.0
    slip.patch.enabled: true
    slip.patch.x:
    - 1.0
    - 3.0
    slip.patch.y:
    - -1.0
    - 1.0
    slip.patch.edge_width: 0.05
    slip.patch.ratio: 0.3
    slip.patch.lateral_gain: 0.2
    slip.patch.active_from_s: -1000000000.0
    slip.patch.active_until_s: 1000000000.0
    slip.patch.time_ramp_s: 0.1
    slip.exogenous.delta_amplitude:
    - 0.0
    - 0.0
    slip.exogenous.delta_frequency_hz: 0.0
    slip.exogenous.delta_phase:
    - 0.0
    - 0.0
    slip.exogenous.eta_amplitude: 0.0
    slip.exogenous.eta_frequency_hz: 0.0
    slip.exogenous.eta_phase: 0.0
    disturbance.constant:
    - 0.0
    - 0.0
    disturbance.step.time_s: 0.0
    disturbance.step.value:
    - 0.0
    - 0.0
    disturbance.sinusoid.amplitude:
    - 1.0
    - -1.0
    disturbance.sinusoid.frequency_hz: 0.2
    disturbance.sinusoid.phase:
    - 0.0
    - 0.5
    disturbance.noise.rms: 0.0
    disturbance.noise.bandwidth_hz: 1.0
    disturbance.noise.components: 16
    disturbance.noise.seed: 0
trajectory:
  ros__parameters:
    use_sim_time: true
    type: circle
    speed: 0.5
    ramp_time_s: 2.0
    rate_hz: 100.0
    frame_id: odom
    circle.center:
    - 0.0
    - 0.0
    circle.radius: 2.0
    circle.start_angle: -1.5707963267948966
controller:
  ros__parameters:
    use_sim_time: true
    method: dob_adp
    rate_hz: 100.0
    torque_limit: 20.0
    lookahead: 0.2
    lambda: 1.0
    e1_min: 0.05
    state_timeout_s: 0.1
    lockstep: true
    weights_file: ''
    weights_save_period_s: 5.0
    nominal.m_G: 10.0
    nominal.m_W: 2.0
    nominal.I_G: 4.0
    nominal.I_W: 0.1
    nominal.I_D: 0.05
    nominal.a: 0.2
    nominal.b: 0.3
    nominal.r: 0.15
    observer.gain: 50.0
    critic.Q:
    - 40.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 40.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 4.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 4.0
    critic.R:
    - 1.0
    - 0.0
    - 0.0
    - 1.0
    critic.alpha_c: 20.0
    critic.alpha_s: 0.5
    critic.update_law: concurrent
    critic.initial_weights:
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    critic.weight_bound: 10000.0
    critic.learn: true
    critic.concurrent.samples: 32
    critic.concurrent.samples_per_step: 2
    critic.concurrent.sample_scale:
    - 0.1
    - 0.1
    - 0.1
    - 0.1
    critic.concurrent.alpha: 4.0
    critic.concurrent.seed: 1
    probing.amplitude: 0.0
    probing.until_s: 0.0
    probing.decay_s: 1000000000.0
simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s:
    - 60.0
    - 120.0
    convergence_tolerance: 0.05
