"""
Tracking controllers (DESIGN 6, 7): one interface, the DOB + ADP law, the baselines, a factory.

- :mod:`.interface`: :class:`~.interface.TrackingController` (the Protocol every method
  implements), :class:`~.interface.Measurement`, :class:`~.interface.ControllerStatus`;
- :mod:`.params`: :class:`~.params.ControllerParams` and the method names;
- :mod:`.dob_adp`: the composite DOB + single-critic ADP controller and its ablations;
- :mod:`.baselines`: PID, kinematic backstepping, feedback-linearising PD (with or without DOB);
- :mod:`.factory`: :func:`~.factory.make_controller`.

Pure Python: no rclpy.
"""
