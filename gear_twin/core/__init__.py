"""
Pure numerical core of gear_twin, ROS-free and I/O-free.

Leaf modules first:

``params`` (GearParams, the leaf) <- ``geometry`` <- ``presets``; ``streams`` (the stream
schema); ``integrate`` (the compiled kernels) <- ``stepper`` (the one stepping interface);
``analysis``, ``lyapunov``, ``regime``, ``observables`` <- ``window`` (the monitor's logic) and
``study`` (points, sweeps) <- ``calibration``; ``published`` (the source's results).
"""
