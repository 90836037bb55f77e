# Parameters of the `foxglove` node (gear_foxglove, installed by gear_dashboard), with their defaults.
#   scripts/ros2run gear_dashboard foxglove --ros-args --params-file config/foxglove.yaml
# (`ros2 run ...` on a real Jazzy install; the file is installed in share/gear_dashboard/config).
# `/**` applies to a bridge in any namespace; `foxglove --help` lists every parameter.
/**:
  ros__parameters:
    host: 127.0.0.1              # address to listen on; not loopback = the network (logged)
    port: 8765                   # WebSocket port; 0 = any free port (logged)
    client_backlog: 256          # messages queued per client before its oldest are dropped
