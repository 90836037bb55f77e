# How far a consumer of the encoder topics has got, for the replay's flow control.
# Published on /gear/encoder/consumed (gear_msgs_py.topics.ENCODER_CONSUMED_TOPIC) by
# gear_runtime.feedback.ConsumerFeedback; optional, not in the contract's topic table.
std_msgs/Header header        # stamp: when the consumer sent this report (its clock)
string consumer               # the consumer node's fully qualified name, e.g. /te_monitor
string[] encoder_ids          # "pinion" and/or "gear", one per entry of end_pulse_indices
uint64[] end_pulse_indices    # per encoder: every pulse below this index has been taken
