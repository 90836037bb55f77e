# What a diagnoser needs besides the TSA's values (gear_msgs_py.tsa_snapshot): carried in
# AngleSignal.context on gear/tsa; empty (status 0) on te_speed and moving_average.
uint8 STATUS_NONE=0
uint8 STATUS_OK=1
uint8 STATUS_COLLECTING=2
uint8 STATUS_FAULT=3
uint8 STATUS_STALE=4
uint8 status                     # 0 none (not a TSA), 1 ok, 2 collecting, 3 fault, 4 stale
string reason                    # the diagnosis line of a fault / stale / collecting update
string rig_id                    # identity of the rig the TSA was taken on
uint32 lines                     # encoder lines per revolution (TSA samples)
uint32 pinion_teeth
uint32 gear_teeth
int32 max_order                  # band limit of the statistics [shaft orders]
uint32 revolutions_target        # revolutions a full TSA averages
float64 pinion_speed_rpm         # mean pinion speed over the averaged revolutions [rpm]
float64[] tsa                    # the TSA in m/s (values is mm/s); empty unless ok
float64[] noise_power            # per-order noise power of the TSA, orders 0.. [(m/s)^2]
uint32 detect_revolutions        # revolutions of the long detection statistics (0: none)
float64 detect_speed_rpm         # their mean pinion speed [rpm]
float64[] detect_window_re       # mean rfft coefficients, orders 0..max_order [m/s]
float64[] detect_window_im
float64[] detect_mean_re         # mean coefficients at the detection orders [m/s]
float64[] detect_mean_im
float64[] detect_variance        # their noise variance [(m/s)^2]
float64 detect_dof               # its degrees of freedom
int64 last_revolution            # newest averaged revolution (-1: none)
float64 last_revolution_end_s    # rig time at its end [s]
float64 recent_pulse_loss        # pulse-loss fraction over the recent window
string[] counter_names           # input counters for the diagnosis KeyValues
float64[] counter_values
uint32 held_revolutions          # revolutions the long average holds (0: none; the depth's
uint32 depth_revolutions         #   rule, depth_average); the window the depth reads without
float64[] depth_window_re        #   a baseline: its mean rfft coefficients, orders
float64[] depth_window_im        #   0..max_order [m/s] (empty: the TSA itself)
