"""Parameters of a running node, read through its ``get_parameters`` service (tests)."""


def get_parameters(ros_node, node_name: str, names: list[str], timeout: float = 30) -> dict:
    """Values of ``names`` on ``node_name``; each must be declared there.

    rclpy's service answers no values at all when one name is not declared. ``ros_node`` is
    the conftest fixture's node (with ``spin_until``); the service must appear within
    ``timeout`` seconds.
    """
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    client = ros_node.create_client(GetParameters, f'{node_name}/get_parameters')
    assert ros_node.spin_until(client.service_is_ready, timeout=timeout), node_name
    # A service seen as ready can still drop the first request: its reply writer may not
    # have matched this client's reader yet (DDS discovery is per endpoint). GetParameters
    # is idempotent, so ask again rather than fail on a loaded machine.
    for _ in range(4):
        fut = client.call_async(GetParameters.Request(names=names))
        if ros_node.spin_until(fut.done, timeout=5):
            return {n: parameter_value_to_python(v)
                    for n, v in zip(names, fut.result().values)}
    raise AssertionError(f'{node_name}: get_parameters unanswered 4 times in 5 s')
