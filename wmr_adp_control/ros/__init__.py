"""
The ROS layer of the controller package (DESIGN 8): message adapters and the nodes.

The nodes (``trajectory``, ``controller``, ``recorder``) are thin: their callbacks convert
messages (:mod:`.adapters`, :mod:`wmr_sim.ros.messages`) and call the pure algorithms.
"""
