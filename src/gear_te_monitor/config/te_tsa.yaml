# Parameters of the `te_tsa` node (gear_te_monitor): TE speed and TSA from the encoders, for a `diagnoser`.
#   scripts/ros2run gear_te_monitor te_tsa --ros-args --params-file config/te_tsa.yaml
# The rows are the `monitor`'s (config/monitor.yaml) that this node owns; `rig`,
# `revolutions`, `indicator_max_order` and `stale_timeout_s` are in both te_tsa and
# diagnoser. `te_tsa --help` lists them; tests/test_ros_habits.py keeps this file equal to
# the node's declarations.
/**:
  ros__parameters:
    rig: ''                      # rig YAML file; '' = the paper's Table 1 rig (read-only)
    revolutions: 10              # revolutions averaged in the TSA (the paper: 10)
    update_every: 1              # revolutions between diagnoses
    indicator_max_order: -1      # shaft orders kept; -1 = 4 N1, 0 = raw TSA
    max_pulse_loss: 0.01         # pulse-loss fraction above which the input is a FAULT
    speed_ratio_tolerance: 0.01  # allowed relative deviation of the speed ratio from N2/N1
    detect_revolutions: 60       # revolutions of the long detection average; 0 = peak rule
    max_update_hz: 20.0          # at most this many diagnoses a second; 0 = no limit
    stale_timeout_s: 1.0         # encoders silent this long -> STALE [s]
    publish_unsubscribed: false  # also build /gear/te_speed with no subscriber (/gear/tsa: always)
