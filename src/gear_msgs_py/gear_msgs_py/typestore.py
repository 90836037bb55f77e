"""A rosbags typestore with the ``gear_msgs`` types, read from the ``.msg`` files.

The ``.msg`` files in ``gear_msgs`` are the single source of truth: they are found in the
installed share directory (``share/gear_msgs/msg``) or, with no built workspace, in the
source tree beside this package. Recordings can then be written and read with rosbags alone.
"""
from __future__ import annotations

from functools import lru_cache
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_msgs_py.batch import EncoderBatch

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

GEAR_MSG_TYPES = ('EncoderIntervals', 'TsaContext', 'AngleSignal', 'CrackEstimate')
ENCODER_INTERVALS = 'gear_msgs/msg/EncoderIntervals'
ENCODER_INTERVALS_V1 = 'gear_msgs/msg/EncoderIntervalsV1'
"""The first release's EncoderIntervals (no ``rig_stamp``: rig time in ``header.stamp``),
registered under this name to decode recordings made with it (:func:`first_release_text`)."""
RIG_STAMP_FIELD = 'builtin_interfaces/Time rig_stamp'
ANGLE_SIGNAL = 'gear_msgs/msg/AngleSignal'
CRACK_ESTIMATE = 'gear_msgs/msg/CrackEstimate'
TSA_CONTEXT = 'gear_msgs/msg/TsaContext'


def msg_dir() -> Path:
    """Directory holding ``gear_msgs``' ``.msg`` files (install tree first, then source)."""
    candidates = []
    env = os.environ.get('GEAR_MSGS_DIR')
    if env:
        candidates.append(Path(env))
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory('gear_msgs')) / 'msg')
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        pass
    here = Path(__file__).resolve()
    candidates += [parent / 'gear_msgs' / 'msg' for parent in here.parents[:4]]
    candidates += [parent / 'src' / 'gear_msgs' / 'msg' for parent in here.parents]
    for cand in candidates:
        if (cand / 'EncoderIntervals.msg').is_file():
            return cand
    raise FileNotFoundError('gear_msgs .msg files not found (set GEAR_MSGS_DIR)')


def msg_definitions() -> dict[str, str]:
    """``{'gear_msgs/msg/X': text}`` for every gear_msgs type."""
    d = msg_dir()
    return {f'gear_msgs/msg/{name}': (d / f'{name}.msg').read_text() for name in GEAR_MSG_TYPES}


def first_release_text(text: str) -> str:
    """The first release's EncoderIntervals definition: ``text`` up to ``rig_stamp``.

    Derived from the current ``.msg`` (fields are only ever appended), so the ``.msg`` file
    stays the one source of truth.
    """
    lines = text.splitlines()
    cut = next(i for i, ln in enumerate(lines) if ln.startswith(RIG_STAMP_FIELD))
    return '\n'.join(lines[:cut]) + '\n'


@lru_cache(maxsize=1)
def gear_typestore() -> Typestore:
    """The ROS 2 Jazzy typestore of rosbags with the gear_msgs types registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, text in msg_definitions().items():
        types.update(get_types_from_msg(text, name))
    types.update(get_types_from_msg(
        first_release_text(msg_definitions()[ENCODER_INTERVALS]), ENCODER_INTERVALS_V1))
    store.register(types)
    return store


def _time(store: Typestore, stamp_s: float) -> Any:
    from gear_msgs_py.codecs import stamp_to_time

    t = stamp_to_time(stamp_s)
    return store.types['builtin_interfaces/msg/Time'](sec=t.sec, nanosec=t.nanosec)


def _header(store: Typestore, stamp_s: float, frame_id: str) -> Any:
    return store.types['std_msgs/msg/Header'](stamp=_time(store, stamp_s), frame_id=frame_id)


def encoder_intervals_record(batch: EncoderBatch, store: Typestore | None = None) -> Any:
    """A rosbags ``EncoderIntervals`` message for ``batch`` (strict checks as the codec)."""
    from gear_msgs_py.codecs import check_float64

    store = store or gear_typestore()
    intervals = check_float64(batch.intervals, 'intervals', positive=True)
    return store.types[ENCODER_INTERVALS](
        header=_header(store, batch.stamp_s, batch.frame_id or f'{batch.encoder_id}_encoder'),
        encoder_id=batch.encoder_id, pulses_per_rev=int(batch.pulses_per_rev),
        first_pulse_index=int(batch.first_pulse_index), intervals=intervals,
        rig_stamp=_time(store, batch.stamp_s))


def serialize_encoder_intervals(batch: EncoderBatch, store: Typestore | None = None) -> bytes:
    """CDR bytes of ``batch`` as an ``EncoderIntervals`` message (what a bag stores)."""
    store = store or gear_typestore()
    return bytes(store.serialize_cdr(encoder_intervals_record(batch, store), ENCODER_INTERVALS))


def deserialize_cdr(data: bytes, typename: str, store: Typestore | None = None) -> Any:
    """``store.deserialize_cdr`` that accepts Fast CDR's trailing alignment padding.

    rclpy (Fast CDR) aligns an empty float64 sequence to 8 bytes and so may end a message
    with up to 7 padding bytes that rosbags' size check rejects; those are retried without.
    """
    from rosbags.serde import SerdeError

    store = store or gear_typestore()
    try:
        return store.deserialize_cdr(data, typename)
    except SerdeError:
        for cut in range(1, 8):
            try:
                return store.deserialize_cdr(data[:-cut], typename)
            except SerdeError:
                continue
        raise


def deserialize_encoder_intervals(data: bytes, store: Typestore | None = None,
                                  first_release: bool = False) -> EncoderBatch:
    """Decode CDR bytes of an ``EncoderIntervals`` into an :class:`EncoderBatch`.

    ``first_release``: the bytes follow the first release's definition (no ``rig_stamp``;
    the rig time is ``header.stamp``), as recordings made with it do.
    """
    from gear_msgs_py.codecs import encoder_batch_from_msg

    store = store or gear_typestore()
    msg = deserialize_cdr(data, ENCODER_INTERVALS_V1 if first_release else ENCODER_INTERVALS,
                          store)
    batch = encoder_batch_from_msg(msg)
    return EncoderBatch(batch.encoder_id, batch.pulses_per_rev, batch.first_pulse_index,
                        batch.stamp_s, np.asarray(batch.intervals, dtype=np.float64),
                        batch.frame_id)


def tsa_context_record(store: Typestore | None = None, snap: Any = None) -> Any:
    """A rosbags ``TsaContext`` of a :class:`~gear_msgs_py.tsa_snapshot.TsaSnapshot`.

    None gives the empty context (status 0) of an AngleSignal that is not a TSA.
    """
    from gear_msgs_py.tsa_snapshot import context_fields

    store = store or gear_typestore()
    return store.types[TSA_CONTEXT](**context_fields(snap))


def deserialize_angle_signal(data: bytes, store: Typestore | None = None) -> Any:
    """Decode CDR bytes of an ``AngleSignal`` (a ``gear/tsa`` with its context), any writer.

    Fast CDR (rclpy, ``ros2 bag record``) aligns the elements of an empty float64 sequence
    to 8 bytes, rosbags does not, so rosbags misreads a Fast CDR TSA whose TSA or
    statistics are empty (COLLECTING, FAULT). rclpy's decoder reads both writers' bytes and
    is used when it is importable; otherwise rosbags' (:func:`deserialize_cdr`).
    """
    try:
        from gear_msgs.msg import AngleSignal
        from rclpy.serialization import deserialize_message
    except ImportError:
        return deserialize_cdr(data, ANGLE_SIGNAL, store)
    return deserialize_message(bytes(data), AngleSignal)
