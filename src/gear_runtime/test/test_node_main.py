"""gear_runtime.node_main: overrides a node does not declare are named, not dropped silently."""
import pytest

rclpy = pytest.importorskip('rclpy')


def test_undeclared_overrides_are_one_warn_line_with_their_owner(ros_domain):
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from gear_runtime.node_main import undeclared_overrides, warn_undeclared_overrides

    ctx = Context()
    rclpy.init(args=['--ros-args', '-p', 'typo_sigma:=3.0', '-p', 'kept:=2'], context=ctx,
               domain_id=ros_domain)
    try:
        node = Node('n', context=ctx, parameter_overrides=[Parameter('theirs', value=1)])
        node.declare_parameter('kept', 0)
        assert node.get_parameter('kept').value == 2
        assert undeclared_overrides(node) == ['theirs', 'typo_sigma']
        lines = []
        node.get_logger().warning = lines.append  # the one line, as run_node logs it
        owners = {'theirs': 'other_node'}
        assert warn_undeclared_overrides(node, lambda n: owners.get(n, '')) == [
            'theirs', 'typo_sigma']
        assert lines == ["ignored, not parameters of n: theirs (other_node's), typo_sigma "
                         '(see --help)']
        node.declare_parameter('typo_sigma', 0.0)
        node.declare_parameter('theirs', 0)
        lines.clear()
        assert warn_undeclared_overrides(node) == [] and lines == []
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
