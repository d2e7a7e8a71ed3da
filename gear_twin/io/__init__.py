"""
I/O of gear_twin: recordings (``bag``: MCAP as rosbag2 writes it) and Rerun (``rerun_log``).

Depends on the numerical core, never on the nodes. Recordings decode with mcap_ros2 (no rclpy);
rclpy is imported lazily, only to convert rclpy QoS objects or build rclpy message classes.
"""
