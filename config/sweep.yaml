# Monte Carlo robustness sweep (DESIGN 21): `sweep --config config/sweep.yaml --runs N
# --duration S --seed K --out DIR`. Not a scenario: it names one (`scenario`, relative to this
# file) and the ranges each run draws from. Run index i draws every parameter from
# numpy.random.default_rng([seed, i, crc32(name)]): the same on any worker or executor.
#
# A draw is recorded as the number drawn: `uniform` and `integer` the value itself,
# `relative: f` the deviation u in [-f, f] (value = base (1 + u)), `scale` the factor
# (base u), `shift` the offset (base + u, every element). `index: i` changes element i only.
# "Mismatch" is drawn on the true plant (plant.robot.*, plant.payload.*); the controller's
# model (controller.nominal.*) stays as the scenario has it.
#
# `sweep --plant mujoco` runs every draw on the MuJoCo plant (DESIGN 24), whose slip comes from
# contact friction on the floor of plant.mujoco.* and not from plant.slip.*: a draw with
# `plants: [...]` applies on those plants only, and `plant_set` adds fixed overrides per plant.
# The analytic slip draws (slip ratios, the patch's placement and skid) are not mapped onto
# friction (a slip ratio is imposed, a friction coefficient only bounds the traction); the
# MuJoCo runs draw the floor's and the patch's mu and the patch's placement instead.

sweep:
  scenario: wmr.yaml
  methods: [dob_adp]
  eval_window: [0.5, 1.0]      # metrics over the second half of --duration (fractions of it)
  set:                         # every run: noisy sensors (their seed is drawn below)
    - plant.sensors.noise_scale=1.0
  plant_set:
    # The chassis' roll and pitch inertias: MuJoCo refuses a body whose vertical moment I_G
    # (drawn up to 4.0 x 1.3 plus a 0.5 payload = 5.7 kg m^2) exceeds their sum (2.5 + 2.5).
    mujoco:
      - plant.mujoco.body_inertia=[3.0, 3.0]
  parameters:
    body_mass:       {key: plant.robot.m_G, relative: 0.3}      # +-30 % against the model
    body_inertia:    {key: plant.robot.I_G, relative: 0.3}
    payload_mass:    {key: plant.payload.mass, uniform: [0.0, 5.0]}        # [kg]
    payload_inertia: {key: plant.payload.inertia, uniform: [0.0, 0.5]}     # [kg m^2]
    # Floor + patch slip ratio up to 0.35: above 0.375 the traction guard (DESIGN 13) reads
    # the slip as a wheel spin and limits the torque (a sweep to 0.5 fails a third of its runs).
    floor_slip:      {key: plant.slip.ratio, uniform: [0.0, 0.05], plants: [analytic]}  # both wheels
    patch_slip:      {key: plant.slip.patch.ratio, uniform: [0.0, 0.3], plants: [analytic]}
    patch_shift_x:   {key: plant.slip.patch.x, shift: [-1.0, 1.0], plants: [analytic]}   # [m]
    patch_shift_y:   {key: plant.slip.patch.y, shift: [-1.0, 1.0], plants: [analytic]}   # [m]
    lateral_skid:    {key: plant.slip.patch.lateral_gain, uniform: [0.0, 0.4], plants: [analytic]}  # [s]
    # MuJoCo floor (plant.mujoco.patches.rectangles: x_min, x_max, y_min, y_max, mu): the dry
    # floor's mu, the patch's mu (ice to wet) and its placement (both edges shift together).
    floor_mu:        {key: plant.mujoco.floor.mu, uniform: [0.5, 1.0], plants: [mujoco]}
    patch_mu:        {key: plant.mujoco.patches.rectangles, index: 4, uniform: [0.03, 0.3], plants: [mujoco]}
    mj_patch_shift_x: {key: plant.mujoco.patches.rectangles, index: [0, 1], shift: [-1.0, 1.0], plants: [mujoco]}   # [m]
    mj_patch_shift_y: {key: plant.mujoco.patches.rectangles, index: [2, 3], shift: [-1.0, 1.0], plants: [mujoco]}   # [m]
    dist_amplitude:  {key: plant.disturbance.sinusoid.amplitude, scale: [0.0, 2.0]}
    dist_frequency:  {key: plant.disturbance.sinusoid.frequency_hz, uniform: [0.05, 1.0]}  # [Hz]
    start_offset_y:  {key: plant.initial_pose, index: 1, shift: [-0.3, 0.3]}   # [m]
    start_heading:   {key: plant.initial_pose, index: 2, shift: [-0.3, 0.3]}   # [rad]
    sensor_seed:     {key: plant.sensors.seed, integer: [0, 1000000]}
  failure:
    rms_control_point_error_m: 0.05   # RMS |x1| over the evaluation window above this [m]
    saturation_s: 1.0                 # a wheel torque at controller.torque_limit for longer [s]
    divergence_error_m: 2.0           # |x1| above this, a non-finite state, or an early stop
