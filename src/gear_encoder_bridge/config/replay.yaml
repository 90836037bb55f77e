# Parameters of the `replay` node (gear_encoder_bridge), with their defaults.
#   scripts/ros2run gear_encoder_bridge replay --ros-args --params-file config/replay.yaml \
#       -p bag:=bags/tooth15_d08
# (`ros2 run ...` on a real Jazzy install; installed in share/gear_encoder_bridge/config).
# `bag` has no default: set it here or with -p. `/**` applies in any namespace. `replay --help`
# lists every parameter; tests/test_ros_habits.py keeps this file equal to the declarations.
# (`topics`, a string array, has no default and is left out: -p topics:="['/gear/encoder/pinion']")
/**:
  ros__parameters:
    bag: ''                      # rosbag2 directory, .mcap file or DAQ file (required)
    rate: 1.0                    # 1.0 = recorded speed, N = N times faster, 0 = without loss
    loop: false                  # replay the window endlessly
    start_offset_s: 0.0          # skip batches stamped less than this after the first [s]
    end_offset_s: 0.0            # stop this long after the first batch [s]; 0 = to the end
    batch_size: 3600             # DAQ files only: intervals per published batch
    clock_hz: 0.0                # CSV counts only: timer clock [Hz]; 0 = from the file
    pulses_per_rev: 0            # DAQ files only: encoder lines; 0 = from the file
    wait_for_subscribers: 1      # matched subscriptions per topic before playback starts
    max_outstanding: 25          # unacknowledged messages per topic before waiting
    consumer_window: 40          # batches the replay may run ahead of a reporting consumer
    consumer_timeout_s: 5.0      # a silent reporting consumer is dropped after this [s]
    progress_period_s: 2.0       # seconds between progress log lines
