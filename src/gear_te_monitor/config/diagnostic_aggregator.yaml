# diagnostic_aggregator analyzers for the gear rig suite (not used inside this repository:
# there is no aggregator in the pip environment; on a real Jazzy install):
#   ros2 run diagnostic_aggregator aggregator_node --ros-args \
#       --params-file $(ros2 pkg prefix gear_te_monitor)/share/gear_te_monitor/config/diagnostic_aggregator.yaml
# then rqt_robot_monitor shows "Gear rigs/Crack monitors/<gearbox> (/rig_a)" and
# "Gear rigs/Encoder links/live (/rig_a)". Status names (gear_msgs_py.diagnosis.status_name):
# "gear_te_monitor: <gearbox name>" in the root namespace, "... (/rig_a)" in /rig_a.
# An item that stops reporting for `timeout` seconds turns STALE here; the monitor itself
# publishes /diagnostics once a second (COLLECTING is OK, "collecting 4/10 revolutions").
analyzers:
  ros__parameters:
    path: Gear rigs
    monitors:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Crack monitors
      find_and_remove_prefix: ['gear_te_monitor: ']
      timeout: 5.0
    encoder_links:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Encoder links
      find_and_remove_prefix: ['gear_encoder_bridge: ']
      timeout: 5.0
