"""Writing synthetic encoder batches to a rosbag2 recording (mcap or sqlite3 storage).

ROS-free: the bag is written with rosbags and the gear_msgs types read from the .msg files
(:mod:`gear_msgs_py.typestore`), so no built workspace is needed. A recording is never
overwritten unless asked to, and a partial recording is removed if writing fails.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
import shutil

import numpy as np

from gear_msgs_py.batch import EncoderBatch, edge_times
from gear_msgs_py.topics import ENCODER_TOPICS
from gear_msgs_py.typestore import ENCODER_INTERVALS, encoder_intervals_record, gear_typestore

STORAGES = ('mcap', 'sqlite3')


class RecordingExistsError(FileExistsError):
    """The output path exists and overwriting was not requested."""


def drop_pulses(batch: EncoderBatch, fraction: float, rng: np.random.Generator
                ) -> list[EncoderBatch]:
    """Lose each pulse interval of ``batch`` with probability ``fraction``.

    A lost interval leaves a gap in ``first_pulse_index``, exactly what an indexed counter
    reports when it misses edges (contract: a gap between messages means lost pulses). The
    pieces keep their true pulse indices and stamps.
    """
    if fraction <= 0.0 or len(batch.intervals) == 0:
        return [batch]
    lost = rng.random(len(batch.intervals)) < fraction
    if not lost.any():
        return [batch]
    pieces = []
    edges = edge_times(batch.intervals)
    keep = np.flatnonzero(~lost)
    if keep.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(keep) > 1) + 1
    for run in np.split(keep, breaks):
        i0 = int(run[0])
        pieces.append(EncoderBatch(batch.encoder_id, batch.pulses_per_rev,
                                   batch.first_pulse_index + i0, batch.stamp_s + edges[i0],
                                   np.ascontiguousarray(batch.intervals[run]), batch.frame_id))
    return pieces


def write_bag(out: str | Path, batches: Iterable[EncoderBatch], storage: str = 'mcap',
              force: bool = False,
              progress: Callable[[int], object] | None = None) -> dict:
    """Write encoder batches to a rosbag2 directory ``out``.

    Args:
        out: Output bag directory; it must not exist unless ``force``.
        batches: Batches in time order (both encoders interleaved).
        storage: ``mcap`` (default) or ``sqlite3``.
        force: Replace an existing ``out``.
        progress: Optional callable ``progress(n_intervals)`` called after each batch.

    Returns:
        Message counts per topic.

    Raises:
        RecordingExistsError: ``out`` exists and ``force`` is false.
        ValueError: Unknown storage, or a batch that breaks the message contract.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    if storage not in STORAGES:
        raise ValueError(f'storage {storage!r} is not one of {", ".join(STORAGES)}')
    out = Path(out)
    if out.exists():
        if not force:
            raise RecordingExistsError(f'{out} exists; not overwriting it (use --force)')
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    store = gear_typestore()
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    counts = {topic: 0 for topic in ENCODER_TOPICS.values()}
    try:
        with Writer(out, version=9, storage_plugin=plugin) as writer:
            conns = {enc: writer.add_connection(topic, ENCODER_INTERVALS, typestore=store)
                     for enc, topic in ENCODER_TOPICS.items()}
            for batch in batches:
                record = encoder_intervals_record(batch, store)
                # Log time: when the batch is complete (its last edge), in rig time.
                t_end = batch.stamp_s + float(np.sum(batch.intervals))
                data = store.serialize_cdr(record, ENCODER_INTERVALS)
                writer.write(conns[batch.encoder_id], int(round(t_end * 1e9)), data)
                counts[ENCODER_TOPICS[batch.encoder_id]] += 1
                if progress is not None:
                    progress(len(batch.intervals))
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    return counts
