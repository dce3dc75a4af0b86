"""
The live view (DESIGN 19): the graph's messages as Foxglove channels, without rclpy.

:mod:`~wmr_adp_control.live.channels` names the channels, their JSON schemas and the named
series (plain numbers in, JSON-ready dicts out); :mod:`~wmr_adp_control.live.scene` builds the
Foxglove scene messages (frame transform, poses, path). The ``viewer`` node
(:mod:`wmr_adp_control.ros.viewer_node`) feeds them from its subscriptions.
"""
