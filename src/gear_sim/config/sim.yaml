# Parameters of the `sim` node (gear_sim), with their defaults for the Table 1 rig.
#   scripts/ros2run gear_sim sim --ros-args --params-file config/sim.yaml
# (`ros2 run ...` on a real Jazzy install; the file is installed in share/gear_sim/config).
# `/**` applies in any namespace (`-r __ns:=/rig_a`). `sim --help` lists every parameter with
# its type and range; tests/test_ros_habits.py keeps this file equal to the declarations.
/**:
  ros__parameters:
    rig: ''                      # rig YAML file; '' = the paper's Table 1 rig (read-only)
    crack_tooth: 15              # cracked pinion tooth (1-based)
    crack_depth: 0.0             # crack depth ratio (model.md 2); 0 = healthy
    crack_growth_per_hour: 0.0   # growth from crack_depth [depth ratio / h]; 0 = fixed crack
    speed_rpm: 1000.0            # pinion speed [rpm]
    power: 2700.0                # transmitted power (load) [W] (read-only)
    rate: 1.0                    # 1.0 = real time
    seed: 0                      # noise seed (read-only)
    batch_size: 1800             # intervals per message (read-only)
    clock_hz: 80000000.0         # counter clock [Hz]; 0 = ideal timing (read-only)
    clock_ppm: 37.0              # counter clock offset [ppm], unknown to the receiver
    jitter_s: 1.0e-09            # rms edge jitter [s] (read-only)
    speed_fluctuation: 0.0       # slow speed fluctuation amplitude (0.02 = +-2 %)
    fluctuation_period_s: 10.0   # period of the speed fluctuation [s]
