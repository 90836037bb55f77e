"""The suite's contract in code: topics, QoS, codecs, diagnosis and bag types.

Modules:
    topics: topic names and QoS profiles (contract "Topics").
    batch: :class:`EncoderBatch`, the ROS-free form of one ``EncoderIntervals`` message.
    codecs: fast numpy <-> ``gear_msgs`` message conversion.
    estimate: :class:`CrackEstimate`, the plain dataclass of ``gear_msgs/CrackEstimate``.
    diagnosis: building and parsing the ``DiagnosticArray`` on ``/gear/diagnosis``.
    typestore: a rosbags typestore with the ``gear_msgs`` types, for bags without a build.

The ROS runtime helpers the nodes share (``node_main``, consumer feedback) are in
:mod:`gear_runtime`.
"""
