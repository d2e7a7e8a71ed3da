"""
I/O of gear_twin: recordings, Rerun, child processes.

Recordings (``bag``: MCAP as rosbag2 writes it), Rerun (``rerun_log``) and child processes that
end with their parent (``children``).

Depends on the numerical core, never on the nodes. Recordings decode with mcap_ros2 (no rclpy);
rclpy is imported lazily, only to convert rclpy QoS objects or build rclpy message classes.
"""
