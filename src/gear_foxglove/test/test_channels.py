"""The bridge's channel table and schemas: every contract topic, schemas a client can use."""
import math

import numpy as np
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from gear_foxglove.channels import (  # noqa: E402
    BRIDGED_TOPICS,
    FoxgloveConfigError,
    check_host,
    message_class,
    ros2msg_schema,
)
from gear_msgs_py import topics  # noqa: E402
from gear_msgs_py.typestore import CRACK_ESTIMATE, gear_typestore  # noqa: E402


def test_every_contract_topic_is_bridged_with_its_publishers_qos():
    contract = {topics.CRACK_TOPIC: topics.CRACK_QOS, topics.TSA_TOPIC: topics.TSA_QOS,
                topics.MOVING_AVERAGE_TOPIC: topics.MOVING_AVERAGE_QOS,
                topics.TE_SPEED_TOPIC: topics.TE_SPEED_QOS,
                topics.DIAGNOSIS_TOPIC: topics.DIAGNOSIS_QOS,
                topics.DIAGNOSTICS_TOPIC: topics.DIAGNOSIS_QOS,
                **{t: topics.ENCODER_QOS for t in topics.ENCODER_TOPICS.values()}}
    assert {b.topic: b.qos for b in BRIDGED_TOPICS} == contract
    latched = {b.topic for b in BRIDGED_TOPICS if b.latched}
    assert latched == {topics.CRACK_TOPIC, topics.TSA_TOPIC, topics.MOVING_AVERAGE_TOPIC}
    for b in BRIDGED_TOPICS:  # the rclpy class exists and is the named type
        cls = message_class(b.typename)
        assert f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}' == b.typename


@pytest.mark.parametrize('typename', sorted({b.typename for b in BRIDGED_TOPICS}))
def test_schema_text_alone_defines_the_type_as_the_publishers_do(typename):
    """A client that knows nothing but the schema text gets the same fields, nested too."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    text = ros2msg_schema(typename)
    parsed = get_types_from_msg(text, typename)
    ours = gear_typestore()
    assert set(parsed) >= {typename}
    for name, (consts, fields) in parsed.items():
        assert (consts, fields) == ours.fielddefs[name], name
    store = get_typestore(Stores.EMPTY)
    store.register(parsed)  # complete: every nested type is in the text


def test_crack_estimate_decodes_from_the_schema_alone():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ours = gear_typestore()
    cls = ours.types[CRACK_ESTIMATE]
    fields = dict(ours.fielddefs[CRACK_ESTIMATE][1])
    values = {}
    for i, name in enumerate(fields):
        if name == 'header':
            values[name] = ours.types['std_msgs/msg/Header'](
                stamp=ours.types['builtin_interfaces/msg/Time'](sec=1_700_000_000, nanosec=5),
                frame_id='pinion')
        else:
            values[name] = i  # distinct per field, so a shifted field shows
    values['state'], values['tooth_id'], values['depth_ratio'] = 2, 15, 0.8
    data = bytes(ours.serialize_cdr(cls(**values), CRACK_ESTIMATE))
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(ros2msg_schema(CRACK_ESTIMATE), CRACK_ESTIMATE))
    msg = store.deserialize_cdr(data, CRACK_ESTIMATE)
    assert (msg.state, msg.tooth_id, msg.depth_ratio) == (2, 15, 0.8)
    assert msg.header.stamp.sec == 1_700_000_000 and msg.header.frame_id == 'pinion'
    for name, v in values.items():
        if name != 'header':
            assert math.isclose(float(getattr(msg, name)), float(np.float64(v))), name


@pytest.mark.parametrize('host,loopback', [('127.0.0.1', True), ('localhost', True),
                                           ('::1', True), ('127.0.0.2', True),
                                           ('0.0.0.0', False), ('192.168.1.20', False),
                                           ('::', False)])
def test_check_host_tells_loopback_from_network(host, loopback):
    assert check_host(host) is loopback


@pytest.mark.parametrize('host', ['', 'my-pc.local', '127.0.0.1:8765', '999.1.1.1'])
def test_check_host_refuses_what_is_not_an_address(host):
    with pytest.raises(FoxgloveConfigError, match='is not an IP address'):
        check_host(host)
