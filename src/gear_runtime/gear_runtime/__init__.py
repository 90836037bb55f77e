"""gear_runtime: what every node of the suite shares at run time (rclpy).

Modules:
    node_main: the Jazzy ``main()`` idiom for all nodes and the parameter descriptors.
    feedback: the consumer-progress protocol between ``replay`` and its subscribers.

Message conversion stays in :mod:`gear_msgs_py`, which this package builds on.
"""
