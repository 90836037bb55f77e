"""Encoder sources of the gear rig monitor: recordings (replay) and live counter devices.

The readers of recordings and the device's frame format live in :mod:`gear_io` (ROS-free,
shared with ``diagnose``); this package adds what is specific to publishing them.

Modules (ROS-free unless noted):
    playback: the replay timeline (offsets, loop seams, pacing) over a recording.
    live: turning device frames into batches, with loss and rejection counters.
    replay_node, live_node: the ``replay`` and ``live`` ROS 2 nodes (rclpy).
"""
