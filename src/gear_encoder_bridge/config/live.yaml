# Parameters of the `live` node (gear_encoder_bridge), with their defaults.
#   scripts/ros2run gear_encoder_bridge live --ros-args --params-file config/live.yaml
# (`ros2 run ...` on a real Jazzy install; installed in share/gear_encoder_bridge/config).
# `/**` applies in any namespace. `live --help` lists every parameter with its type and
# range; tests/test_ros_habits.py keeps this file equal to the node's declarations.
/**:
  ros__parameters:
    transport: udp               # device link: udp or serial
    bind: 127.0.0.1              # UDP: local address (loopback only by default)
    port: 47800                  # UDP: port
    device: /dev/ttyUSB0         # serial: device path (or a pyserial URL)
    baud: 921600                 # serial: baud rate
    max_counts: 8192             # largest frame accepted, in counts
    pulses_per_rev: 3600         # encoder lines, published in every batch
    udp_buffer_bytes: 4194304    # UDP: socket receive buffer requested from the kernel
    reconnect_max_s: 10.0        # serial: longest wait between attempts to reopen the port [s]
    report_period_s: 5.0         # seconds between counter log lines
