# gear_twin nodes. Model parameters not listed here come from the preset (see README, "ROS 2").
# /**/ matches the node in any namespace (twin.launch.py namespace:=left, the fleet).
/**/gear_sim:
  ros__parameters:
    preset: seed
    omega: 2.3                 # forcing / omega_n (seed: 2.2-2.58 chaotic, 2.6-2.72 mostly period 2, >= 2.73 period 1)
    backlash: 1.0              # half backlash / b_c
    time_scale: 0.004          # simulated s per wall s: forcing at ~17 Hz on the wall clock
    publish_rate: 50.0         # Hz: one chunk (and one message per topic) per 20 ms
    steps_per_period: 64       # RK4 steps per forcing period (read-only; kinks located); the
                               # step 2 pi / (omega steps) must be RK4-stable: omega >= 0.0998 (seed)
    samples_per_period: 32     # published samples per forcing period (use 4 at time_scale 1.0)
    ramp_parameter: ""         # "omega" or "backlash" starts a live ramp
    ramp_start: 3.0
    ramp_end: 2.3
    ramp_duration: 20.0        # wall-clock s
    warmup_periods: 1000       # forcing periods integrated before the first sample (0: cold start)
    joint_state_rate: 10.0     # Hz of gear/joint_states (sensor_msgs/JointState)
    hardware_id: gear_twin     # hardware_id of the /diagnostics status

/**/gear_monitor:
  ros__parameters:
    mode: twin
    window_periods: 64         # forcing periods per analysed window
    hop_periods: 16            # forcing periods between windows
    hysteresis_windows: 2      # windows a regime must hold before the alert changes
    stale_timeout: 2.0         # wall-clock s without /gear/state -> STALE
    settling_windows: 4        # windows after a reset in which chaos is WARN (settling), not ERROR
    hardware_id: gear_twin
