# Parameters of the `monitor` node (gear_te_monitor), with their defaults.
#   scripts/ros2run gear_te_monitor monitor --ros-args --params-file config/monitor.yaml
# (`ros2 run ...` on a real Jazzy install; the file is installed in share/gear_te_monitor/config).
# `/**` applies to a monitor in any namespace (`-r __ns:=/rig_a`); name the node to target one
# (`/rig_a/monitor:`). `monitor --help` lists every parameter with its type and range;
# tests/test_ros_habits.py keeps this file equal to the node's declarations.
/**:
  ros__parameters:
    rig: ''                      # rig YAML file; '' = the paper's Table 1 rig (read-only)
    revolutions: 10              # revolutions averaged in the TSA (the paper: 10)
    update_every: 1              # revolutions between diagnoses
    indicator_max_order: -1      # shaft orders kept; -1 = 4 N1, 0 = raw TSA
    detect_sigma: 6.0            # crack detection threshold [MAD spreads of the moving average]
    detect_rel: 0.002            # crack detection threshold relative to the baseline
    thresh_sigma: 3.0            # zone threshold [MAD spreads]
    thresh_rel: 0.05             # zone threshold relative to the peak height
    max_pulse_loss: 0.01         # pulse-loss fraction above which the input is a FAULT
    speed_ratio_tolerance: 0.01  # allowed relative deviation of the speed ratio from N2/N1
    power_w: 0.0                 # load of the depth curves [W]; <= 0 = the rig's operation.power
    detect_revolutions: 60       # revolutions of the long detection average; 0 = peak rule
    detect_false_alarm: 1.0e-06  # false-alarm probability of one detection window
    max_update_hz: 20.0          # at most this many diagnoses a second; 0 = no limit
    stale_timeout_s: 1.0         # encoders silent this long -> STALE [s]
    curves_cache: ''             # depth-curve cache; '' = ~/.cache/gear_te_monitor (read-only)
    build_curves: true           # simulate missing depth curves in the background (read-only)
    history_db: default          # diagnosis history; default = $XDG_STATE_HOME/gear_te_monitor/, '' = off (read-only)
    publish_unsubscribed: false  # also build /gear/te_speed, /gear/moving_average, /gear/tsa (monitor) with no subscriber
