"""
``demo``: run the ROS graph on a scenario, record it, report it.

    demo [--config FILE] [--name NAME] [--duration S] [--realtime] [--plant mujoco]
         [--set section.key=value ...]

1. Validates the scenario (``wmr_adp_control.config.load_scenario``; exit 2 with the message on
   an invalid one) and writes it, overrides applied, to ``runs/<name>/config.yaml``.
2. Starts the nodes as separate processes, the installed executables of
   ``<prefix>/lib/wmr_adp_control/`` with ``--ros-args --params-file runs/<name>/config.yaml``:
   ``recorder`` first (so nothing is missed), then ``plant``, ``estimator`` (only with
   ``simulation.estimator: true``; it publishes ``odom`` from the plant's sensors, DESIGN 16.5)
   and ``controller`` and, once the recorder has matched their topics (in real time also once
   the plant reports waiting un-armed and the controller having its state), ``trajectory``
   last (the loop closes with its first reference; DESIGN 8.2, 8.4). Their output goes to
   ``runs/<name>/logs/<node>.log``.
3. Runs the scenario duration in lockstep simulated time (as fast as the loop goes; the plant
   owns ``/clock``), or in real time with ``--realtime`` (lockstep off, ``use_sim_time`` off),
   showing progress on one terminal line: simulated time, real-time factor, control-point error,
   rate of change of the critic weights.
4. Stops the graph in order (plant, then estimator, controller and trajectory, then the
   recorder, which drains and closes the bag): SIGINT, then SIGTERM, then SIGKILL, each with a
   bounded wait. A Ctrl-C of the demo does the same (a second one hurries it).
5. Runs ``report`` on ``runs/<name>/bag`` into ``runs/<name>/report/`` and prints the metrics.

With ``--plant mujoco`` the node ``plant`` is the executable ``plant_mujoco`` (the MuJoCo
robot, DESIGN 24); everything else is the same.

With ``--live`` the ``viewer`` (a Foxglove WebSocket server, DESIGN 19) runs next to the graph
and the demo prints its URL (:mod:`.live`).

DDS discovery stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless set.

Modules: :mod:`.config_file` (the scenario as a parameter file), :mod:`.monitor` (the rclpy
node that follows the run, and the progress line), :mod:`.live` (``--live``), :mod:`.cli` (the
orchestration and the entry point ``main``).
"""
