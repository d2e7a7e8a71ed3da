"""Test support shared by the test suite and the benchmarks (``probe``: a ROS 2 test client)."""
