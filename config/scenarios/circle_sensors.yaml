# Scenario 'sensors' on the circle: the default scenario (config/wmr.yaml) measured by a real
# robot's sensors: white noise at the issue's scale 1 on odom (2 mm, 2 mrad, 0.01 m/s,
# 0.01 rad/s) and the wheel speeds (0.05 rad/s), with the covariance in the messages. The
# controller reads the noisy odom directly (no estimator): its observer filters (DESIGN 4.4).
plant:
  ros__parameters:
    use_sim_time: false          # the plant owns time in lockstep; it publishes /clock
    integration_rate_hz: 500.0   # RK4 rate; torque held (ZOH). 100 Hz already agrees to 2e-10 m here
    lockstep: true               # publish state, wait for that step's command, integrate one period
    control_period_s: 0.01       # simulated time per lockstep step (= 1 / controller rate_hz)
    lockstep_timeout_s: 2.0      # longest wall-clock wait for a command; then the held command, zero torque once it is command_timeout_s old
    publish_rate_hz: 100.0       # real-time mode only
    command_timeout_s: 0.1       # zero torque when the last command is older than this
    max_effort: 40.0             # actuator limit [N m]
    initial_pose: [0.0, -2.1, 0.0]   # M starts 10 cm outside the circle
    initial_velocity: [0.0, 0.0]     # at rest: forward [m/s], yaw rate [rad/s]
    sensors:                     # DESIGN 15; sigmas at their defaults
      seed: 1
      noise_scale: 1.0
    robot:                       # the plant's true robot: paper Table 1
      m_G: 10.0
      m_W: 2.0
      I_G: 4.0
      I_W: 0.1
      I_D: 0.05
      a: 0.2
      b: 0.3
      r: 0.15
    payload: {mass: 0.0, inertia: 0.0}   # plant-only mismatch
    slip:
      ratio: [0.0, 0.0]          # uniform slip ratio of the floor [right, left]
      lateral_gain: 0.0          # uniform lateral skid
      patch:                     # a wet strip across the right-hand side of the circle
        enabled: true
        x: [1.0, 3.0]
        y: [-1.0, 1.0]
        edge_width: 0.05
        ratio: 0.3               # 30 % traction loss inside
        lateral_gain: 0.2        # and the robot skids outward in the turn
        active_from_s: -1.0e9
        active_until_s: 1.0e9
        time_ramp_s: 0.1
      exogenous:
        delta_amplitude: [0.0, 0.0]
        delta_frequency_hz: 0.0
        delta_phase: [0.0, 0.0]
        eta_amplitude: 0.0
        eta_frequency_hz: 0.0
        eta_phase: 0.0
    disturbance:
      constant: [0.0, 0.0]
      step: {time_s: 0.0, value: [0.0, 0.0]}
      sinusoid:                  # external torque on the wheels
        amplitude: [1.0, -1.0]
        frequency_hz: 0.2
        phase: [0.0, 0.5]
      noise: {rms: 0.0, bandwidth_hz: 1.0, components: 16, seed: 0}
    traction:                    # friction-limited tyres (DESIGN 2.6); off: the paper's kinematic slip
      enabled: false             # true needs every slip.* model off (refused otherwise)
      mu: 0.8                    # floor friction coefficient outside the patch
      drive_load_fraction: 0.8   # share of the weight on the driven wheels (caster: the rest)
      regularisation_speed: 0.4  # v0 [m/s]: slip ratio (r w - v) / max(|r w|, |v|, v0)
      curve: {B: 10.0, C: 1.9, E: 0.97}   # magic formula; peak mu N at slip 0.18
      patch:                     # rectangular low-friction region, logistic edge
        enabled: false
        x: [-1.0, 1.0]
        y: [-1.0, 1.0]
        edge_width: 0.05
        mu: 0.03

trajectory:
  ros__parameters:
    use_sim_time: true
    type: circle
    speed: 0.5                   # m/s (0.25 rad/s on the 2 m circle)
    ramp_time_s: 2.0
    rate_hz: 100.0
    frame_id: odom
    circle: {center: [0.0, 0.0], radius: 2.0, start_angle: -1.5707963267948966}

controller:
  ros__parameters:
    use_sim_time: true
    method: dob_adp
    rate_hz: 100.0
    torque_limit: 20.0
    lookahead: 0.2               # L [m]
    lambda: 1.0
    e1_min: 0.05
    state_timeout_s: 0.1
    lockstep: true
    odom_frame: odom             # odometry and reference must name these frames (else rejected)
    base_frame: base_link
    weights_file: ""
    weights_save_period_s: 5.0
    encoder_speed_sigma: 0.05    # the encoders' noise (JointState carries no covariance)
    nominal:                     # the controller's model of the robot (Table 1)
      m_G: 10.0
      m_W: 2.0
      I_G: 4.0
      I_W: 0.1
      I_D: 0.05
      a: 0.2
      b: 0.3
      r: 0.15
    observer:
      gain: 50.0                 # l_d [1/s]: 20 ms time constant (discretised in d_hat form, DESIGN 4.2)
    critic:
      Q: [40.0, 0.0, 0.0, 0.0,
          0.0, 40.0, 0.0, 0.0,
          0.0, 0.0, 4.0, 0.0,
          0.0, 0.0, 0.0, 4.0]
      R: [1.0, 0.0, 0.0, 1.0]    # the paper's R = I
      alpha_c: 20.0
      alpha_s: 0.5
      update_law: concurrent     # 'gradient' = the paper's law (eq. 25) alone
      initial_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      weight_bound: 10000.0
      learn: true
      concurrent:                # value iteration on HJB residuals at stored states (no probing)
        samples: 32
        samples_per_step: 2
        sample_scale: [0.1, 0.1, 0.1, 0.1]
        alpha: 4.0                # per-state step alpha*samples/(samples_per_step*rate_hz) = 0.64 (< 0.8)
        seed: 1
    probing:
      amplitude: 0.0
      until_s: 0.0
      decay_s: 1.0e9
    traction:                    # wheel-spin guard (DESIGN 13): regulates a spinning wheel's slip
      enabled: true
      slip_threshold: 0.1        # s0 [m/s]: a spin when |r w - v| > s0 + slip_ratio |v|
      slip_ratio: 0.6            # admits kinematic slip ratios S < 0.375 (0.3: s = 0.43 |v|)
      release_fraction: 0.5      # release below half the spin threshold (hysteresis)
      hold_s: 0.1                # for this long, and once the command fits under the ceiling
      target_slip: 0.04          # s_t [m/s]: slip held while limited (stable side of the curve)
      target_ratio: 0.0          # k_t: target slip added per unit contact speed
      slip_gain: 8.0             # k_s [N m s/m]: ceiling = transmissible - k_s (slip - target)
      onset_accel: 2.5           # [m/s^2]: slip growing faster is a spin setting in (hold learning)
      onset_slip: 0.05           # [m/s]: no onset below this slip
      slip_damping: 10.0         # k_d [N m s/m]: dob_adp_traction takes k_d s off a wheel while its slip rises (DESIGN 13.1)
      damping_hold_s: 1.0        # the damping stays on this long after the last rising slip
      damping_onset_accel: 0.3   # [m/s^2]: a slip growing faster switches the damping on
      damping_onset_slip: 0.02   # [m/s]: not below this slip
    supervisor:                  # start anywhere (DESIGN 14): recovery law far from the path
      enabled: true
      enter: {radius: 0.2, speed: 0.3, heading: 0.5, lead: 0.1}    # R_in: the local law may take over
      leave: {radius: 0.3, speed: 0.6, heading: 1.0, lead: 0.07}   # R_out: it keeps control (lead >= e1_min)
      dwell_s: 0.2               # time in R_in before the hand-over [s]
      blend_s: 0.5               # torque blend recovery -> local [s]
      recovery:                  # drives P_r = M + l heading onto the reference's point
        gain: 2.0                # k [1/s] near
        speed: 1.5               # v_max [m/s] far (beyond the reference's speed)
        lookahead: 0.4           # l [m]
        wheel_kp: 3.0            # twist loop [N m s/rad]
        wheel_ki: 20.0           # [N m/rad]

simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s: [60.0, 120.0]
    convergence_tolerance: 0.05
