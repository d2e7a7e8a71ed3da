"""
Offline work of gear_twin, on top of the core and the I/O layer; none of it needs rclpy.

``reanalyse`` (a recording through the monitor's window logic), ``reproduce`` (the source's whole
study), ``regime_map`` (2-D maps), ``campaign`` (the calibration search), ``distributed`` (chunks
on dask.distributed), ``figures`` (matplotlib) and ``outputs`` (the study commands' files).
"""
