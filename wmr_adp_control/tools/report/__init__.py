"""
``report BAG --out DIR [--config YAML]``: figures, metrics.json and summary.md from a rosbag2.

Reads
-----
- a rosbag2 (sqlite3 or mcap; the ``recorder``'s or one from ``ros2 bag record``) with the
  topics of DESIGN 8, also under a namespace (topics are matched by name suffix); an incomplete
  bag (no metadata.yaml) is recovered first (:func:`wmr_adp_control.bag.recovery.recover_bag`);
- optionally the scenario YAML the run used (``--config``; default ``config.yaml`` in the bag
  directory or next to it): evaluation window, tracking parameters, slippery patch, torque
  limits and W*.

Series
------
All series are taken at the controller's control instants, the stamps ``t`` inside
``controller/tracking_error`` (times in s, since the first control step for a real-time run),
so that the metrics (:func:`wmr_adp_control.metrics.compute_metrics`, as in ``simulate``) are
comparable with the offline run of the same config:

- control-point error ``hypot(x1_1, x1_2)`` [m], position error ``|p_d - M|`` [m] and the
  wrapped heading error [rad] from ``controller/tracking_error`` (from odom and the reference
  when that topic is missing);
- torques ``[tau_R, tau_L]`` [N m] and critic weights, one per control step (pairing rules:
  :func:`wmr_adp_control.tools.report.data.extract`);
- the true lumped disturbance [m/s^2] from ``plant/ground_truth``
  (:mod:`wmr_adp_control.tools.report.physics`) next to the observer's estimate.

Writes into ``DIR``
-------------------
- ``metrics.json``: the DESIGN 9 metrics of the evaluation window
  (:data:`wmr_adp_control.tools.report.summary.DESIGN_METRIC_KEYS` and more);
- ``summary.md``: the metrics, the figures, notes on what was missing and the message counts;
- the PNG figures of :data:`wmr_adp_control.tools.report.figures.FIGURES` (counterparts of the
  paper's Figs. 3-8 and beyond), each only when its series are available.

Modules: ``data`` (bag -> :class:`~wmr_adp_control.tools.report.data.RunData`), ``physics``
(true disturbance, W*), ``figures``, ``summary`` and ``cli``
(:func:`~wmr_adp_control.tools.report.cli.write_report`, ``main``).
"""
