# Parameters of the `dashboard` node (gear_dashboard), with their defaults.
#   scripts/ros2run gear_dashboard dashboard --ros-args --params-file config/dashboard.yaml
# (`ros2 run ...` on a real Jazzy install; installed in share/gear_dashboard/config).
# `dashboard --help` lists every parameter; tests/test_ros_habits.py keeps this file equal to
# the declarations.
/**:
  ros__parameters:
    host: 127.0.0.1              # listening address (loopback; else also allow_remote)
    port: 8080                   # TCP port of the page (0 = any free port)
    allow_remote: false          # serve on a non-loopback host
    rig: ''                      # rig file for the pinion picture ('' = Table 1 rig)
    rigs: ['/']                  # namespaces shown from the start; more found on /diagnostics
    stale_after_s: 3.0           # monitor silent this long -> STALE [s]
    poll_s: 0.1                  # how often each open page looks for new data [s]
