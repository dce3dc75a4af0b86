# Scenario 'low_friction' on the figure-eight: friction-limited tyres (DESIGN 2.6) on a mu 0.8
# floor with an icy strip (mu 0.03) across the right-hand lobe, where the floor holds at most
# 0.03 * 55 N = 1.6 N per wheel (0.25 N m at the wheel). No kinematic slip model (they
# are refused with traction). Keys not given take the parameter defaults (the same for the
# nodes and simulate).
plant:
  ros__parameters:
    use_sim_time: false
    initial_pose: [0.0, -0.1, 0.6435]
    traction:
      enabled: true
      mu: 0.8
      patch:
        enabled: true
        x: [0.8, 2.6]
        y: [-1.0, 1.0]
        edge_width: 0.05
        mu: 0.03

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
