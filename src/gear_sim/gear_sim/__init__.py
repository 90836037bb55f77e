"""gear_sim: the paper's helical gear model and the synthetic-encoder `sim` node.

The science modules (``stiffness``, ``dynamics``, ``encoder``) are pure numpy/scipy and never
import rclpy, so they can be used and tested without a ROS installation. The rig they model
and its geometry come from :mod:`gear_rig`. ``emulator`` feeds the model's encoders to a
counter-device emulator (:mod:`gear_io.emulator`); ``make_bag`` writes them to a bag
(:mod:`gear_io.bag_writer`); ``sim_node`` publishes them.
"""
