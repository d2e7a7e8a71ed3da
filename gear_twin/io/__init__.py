"""
I/O of gear_twin: MCAP logs (``mcap_log``) and Rerun recordings (``rerun_log``).

Depends on the numerical core, never on the nodes. rclpy is imported lazily, only by the
functions that decode CDR or convert rclpy QoS objects, so the readers work without a ROS graph.
"""
