# A batch of consecutive pulse intervals of one shaft encoder.
std_msgs/Header header     # stamp: the publisher's clock (wall or sim time, as every other
                           # topic) when the batch was published; frame_id: encoder frame
string encoder_id          # "pinion" (input shaft) or "gear" (output shaft)
uint32 pulses_per_rev      # encoder lines (3600 on the paper's rig)
uint64 first_pulse_index   # edges counted from the source's start; edge k sits at shaft
                           # angle (k mod pulses_per_rev) * 360/pulses_per_rev degrees
                           # from the encoder's index mark
float64[] intervals        # intervals[i] = t(edge first+i+1) - t(edge first+i), seconds
builtin_interfaces/Time rig_stamp  # rig time of edge first_pulse_index: the source's own
                           # clock (counter, model, recording), on which the intervals lie.
                           # Appended after the first release; a recording made before it
                           # has no rig_stamp and holds the rig time in header.stamp.
