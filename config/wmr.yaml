# Default scenario of wmr_adp_control: a circle crossing a slippery floor patch under a
# sinusoidal wheel-torque disturbance, the paper's Table 1 robot, R = I and a 4x4 Q.
#
# One file serves every node (ros2 run ... --ros-args --params-file config/wmr.yaml) and the
# offline tools (simulate --config config/wmr.yaml). Nested keys become dotted ROS parameter
# names: plant.ros__parameters.robot.m_G is the parameter robot.m_G of the node 'plant'.
# Units are SI throughout; every key, its range and its meaning are listed by the node's
# parameter descriptors (and in README.md, "Parameters").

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
    wheels:                      # DESIGN 17.1: the driver's joints (names, command order, signs)
      right_joint: right_wheel_joint
      left_joint: left_wheel_joint
      right_sign: 1.0            # -1.0: a mirrored motor (positive velocity drives backwards)
      left_sign: 1.0
      command_joints: [right_wheel_joint, left_wheel_joint]   # the effort controller's joints
    initial_pose: [0.0, -2.1, 0.0]   # M starts 10 cm outside the circle
    initial_velocity: [0.0, 0.0]     # at rest: forward [m/s], yaw rate [rad/s]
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
    sensors:                     # DESIGN 15: what the simulated robot's sensors report
      seed: 0
      noise_scale: 0.0           # multiplies every sigma below; 0: perfect odom and encoders (the paper)
      odom: {publish: true, position_sigma: 0.002, yaw_sigma: 0.002, forward_sigma: 0.01,
             lateral_sigma: 0.01, yaw_rate_sigma: 0.01, rate_hz: 100.0, latency_s: 0.0}
      encoders: {speed_sigma: 0.05, ticks_per_rev: 0, rate_hz: 100.0, latency_s: 0.0}
      imu: {enabled: false, rate_hz: 100.0, latency_s: 0.0, gyro_sigma: 0.005, accel_sigma: 0.05,
            gyro_bias_walk: 1.0e-4, accel_bias_walk: 1.0e-3}
      wheel_odometry: {enabled: false, pose_sigma: [0.01, 0.01, 0.01], twist_sigma: [0.02, 0.02]}
      fix: {enabled: false, rate_hz: 10.0, latency_s: 0.05, position_sigma: 0.01, yaw_sigma: 0.01}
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
    mujoco:                      # plant_mujoco / --plant mujoco only (DESIGN 24): slip from contact friction
      timestep_s: 0.0025         # engine step (4 per 10 ms period); a period is a whole number of them
      integrator: implicitfast
      gravity: 9.81
      floor:
        mu: 0.9                  # dry floor
        extent: [-20.0, 20.0, -20.0, 20.0]   # [x_min, x_max, y_min, y_max] m; off it the robot falls (the plant halts)
      patches:                   # rectangles of their own friction: x_min, x_max, y_min, y_max [m], mu
        enabled: true
        rectangles: [1.0, 3.0, -1.0, 1.0, 0.03]   # ice across the right-hand side of the circle
      contact: {time_constant_s: 0.005, damping_ratio: 1.0}   # MuJoCo solref (>= 2 time steps)
      body_inertia: [2.5, 2.5]   # chassis about the forward and lateral axes [kg m^2]; robot.I_G is the vertical
      com_height: 0.0            # G above the axle [m]
      caster: {radius: 0.05, x: [0.714, -0.3], clearance: [0.0, 0.005]}   # front carries 0.2 of the weight; rear only stops a tip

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
    state_timeout_s: 0.1         # zero torque once an input is older (lockstep: by stamps; real time: watchdog at rate_hz)
    lockstep: true               # false (real time): event driven, one step per new state as it arrives, the command marked with its stamp (DESIGN 22)
    odom_frame: odom             # odometry and reference must name these frames (else rejected)
    base_frame: base_link
    wheels:                      # as the robot's driver names and turns them (DESIGN 17.1)
      right_joint: right_wheel_joint
      left_joint: left_wheel_joint
      right_sign: 1.0
      left_sign: 1.0
      command_joints: [right_wheel_joint, left_wheel_joint]   # wheel_effort_controller joints
    weights_file: ""
    weights_save_period_s: 5.0
    encoder_speed_sigma: 0.05    # wheel-speed noise [rad/s]: JointState has no covariance (the guard allows 4.5 sigma)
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
      kalman:                    # noisy odometry (covariance > 0): Kalman form, DESIGN 4.4
        enabled: true            # false: the lag observer on the raw states, whatever the noise
        accel_psd: 1.0e-5        # q_a [m^2/s^3]: x2's acceleration besides d
        disturbance_psd: 1.0     # q_d [m^2/s^5]: d a random walk (robust; DESIGN 4.4)
        disturbance_rate_psd: 0.0   # q_r [m^2/s^7]: > 0 adds a slope (more accurate, less robust)
        initial_std: 1.0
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
      noise_sigmas: 4.5          # thresholds raised by 4.5 std of the slip's measurement noise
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

estimator:                       # DESIGN 16: fuses wheel odometry, IMU and fixes into odom
  ros__parameters:
    use_sim_time: true
    history_s: 1.0               # late readings within this are fused in stamp order
    timeout_s: 0.5               # no IMU and no wheel odometry for this long: stop publishing
    process: {angular_accel_psd: 0.5, twist_accel_psd: 1.0, gyro_bias_psd: 1.0e-6,
              accel_bias_psd: 1.0e-5}
    wheel_odom: {slip_speed: 0.03, slip_yaw_rate: 0.03, slip_time_s: 0.5}   # slip allowance

simulation:
  ros__parameters:
    duration_s: 120.0
    eval_window_s: [60.0, 120.0]
    convergence_tolerance: 0.05
    estimator: false             # offline: the controller reads odom (true: the estimator's fusion)
