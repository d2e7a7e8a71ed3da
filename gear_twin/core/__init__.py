"""Pure numerical core of gear_twin: model, stepping, analysis. No ROS or I/O imports."""
