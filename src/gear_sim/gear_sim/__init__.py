"""gear_sim: the paper's helical gear model and the synthetic-encoder `sim` node.

The science modules are pure numpy/scipy and never import rclpy, so they can be used and
tested without a ROS installation:

* ``tooth_stiffness``: slice-pair stiffness k'(s) by the potential-energy method, root crack;
* ``stiffness``: the helical mesh stiffness K_m(theta) over the teeth in contact;
* ``equations``: the 6-DOF equations (parameters, matrices, modes, static equilibrium);
* ``periodic``: the exact periodic RK4 steady state; ``response``: the time response;
* ``dynamics``: the solvers (steady state, plain RK4) and the model's public names;
* ``edges``: noise-free encoder edge times; ``encoder``: counter, noise and batch stream.

The rig they model and its geometry come from :mod:`gear_rig`. ``scenario`` validates a
run's crack, speed and load; ``emulator`` feeds the model's encoders to a counter-device
emulator (:mod:`gear_io.emulator`); ``make_bag`` writes them to a bag
(:mod:`gear_io.bag_writer`); ``sim_node`` publishes them.
"""
