# A signal on a uniform pinion-angle grid.
std_msgs/Header header
string name                # te_speed | tsa | residual | moving_average
string unit                # e.g. mm/s
float64 angle_start_deg
float64 angle_step_deg
uint32 revolutions         # revolutions averaged into it (1 = a single revolution)
float64[] values
gear_msgs/TsaContext context  # gear/tsa only: what the diagnosis needs (status 0 elsewhere)
