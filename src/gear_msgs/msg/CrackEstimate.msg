# The typed diagnosis, for plots and programs.
std_msgs/Header header
uint8 COLLECTING=0
uint8 HEALTHY=1
uint8 CRACK=2
uint8 FAULT=3              # input problem; see /gear/diagnosis message
uint8 state
int32 tooth_id             # 1-based pinion tooth, 0 when none
float64 zone_start_deg     # corrected crack zone (paper eq. 22-23)
float64 zone_end_deg
float64 depth_ratio        # combined estimate; NaN when none
float64 depth_crest_factor
float64 depth_impulse_factor
float64 depth_clearance_factor
float64 depth_s_r
float64 depth_s_alpha
float64 crest_factor
float64 impulse_factor
float64 clearance_factor
float64 s_r
float64 s_alpha
uint32 revolutions         # revolutions in the average behind this estimate
float64 pinion_speed_rpm
# Added after the first release (append-only).
uint8 FLAG_OK=0            # per-indicator depth flags: estimate inside the curve's range
uint8 FLAG_LOW=1           # value below the curve's healthy end (depth below resolution)
uint8 FLAG_HIGH=2          # value above the curve's end (beyond the deepest simulated crack)
uint8 FLAG_FLAT=3          # curve too flat against its noise to resolve a depth
uint8 FLAG_INVALID=4       # no value (not measured, non-finite) or no curves
uint8 CALIBRATION_NONE=0
uint8 CALIBRATION_OK=1
uint8 CALIBRATION_POOR=2
float64 depth_low          # 90 % interval of depth_ratio; when depth_ratio is NaN because
float64 depth_high         # the crack is below the curves' resolution, depth_high = it
float64 depth_mean_all     # mean of the in-range estimates of all five indicators
uint8 depth_flag_crest_factor
uint8 depth_flag_impulse_factor
uint8 depth_flag_clearance_factor
uint8 depth_flag_s_r
uint8 depth_flag_s_alpha
int32 runner_up_tooth      # second-best tooth, 0 when none
float64 tooth_confidence   # 0..1, NaN when no tooth
uint8 calibration          # CALIBRATION_*: the rig model behind the curves
float64 power_w            # operating point of the curves: load [W] (speed: pinion_speed_rpm)
float64 onset_time         # rig time of the confirmed crack onset [s], NaN when none
float64 growth_rate_per_hour  # depth ratio per hour, NaN when unknown
float64 growth_rate_low    # its 90 % interval [1/h] (window noise and the curves' error),
float64 growth_rate_high   # NaN when unknown
