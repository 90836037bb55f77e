# Parameters of the `diagnoser` node (gear_te_monitor): crack location and depth from `/gear/tsa`.
#   scripts/ros2run gear_te_monitor diagnoser --ros-args --params-file config/diagnoser.yaml
# The rows are the `monitor`'s (config/monitor.yaml) that this node owns; `rig`,
# `revolutions`, `indicator_max_order` and `stale_timeout_s` are in both te_tsa and
# diagnoser. `diagnoser --help` lists them; tests/test_ros_habits.py keeps this file equal to
# the node's declarations.
/**:
  ros__parameters:
    rig: ''                      # rig YAML file; '' = the paper's Table 1 rig (read-only)
    revolutions: 10              # revolutions averaged in the TSA (the paper: 10)
    indicator_max_order: -1      # shaft orders kept; -1 = 4 N1, 0 = raw TSA
    detect_sigma: 6.0            # crack detection threshold [MAD spreads of the moving average]
    detect_rel: 0.002            # crack detection threshold relative to the baseline
    thresh_sigma: 3.0            # zone threshold [MAD spreads]
    thresh_rel: 0.05             # zone threshold relative to the peak height
    power_w: 0.0                 # load of the depth curves [W]; <= 0 = the rig's operation.power
    detect_false_alarm: 1.0e-06  # false-alarm probability of one detection window
    stale_timeout_s: 1.0         # encoders silent this long -> STALE [s]
    curves_cache: ''             # depth-curve cache; '' = ~/.cache/gear_te_monitor (read-only)
    build_curves: true           # simulate missing depth curves in the background (read-only)
    history_db: default          # diagnosis history; default = $XDG_STATE_HOME/gear_te_monitor/, '' = off (read-only)
    publish_unsubscribed: false  # also build /gear/moving_average with no subscriber
