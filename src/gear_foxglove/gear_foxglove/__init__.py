"""Foxglove WebSocket bridge of the gear rig monitor (foxglove-sdk).

For machines without the C++ ``foxglove_bridge``: the suite's topics with their ros2msg
schemas and CDR payloads.
"""
