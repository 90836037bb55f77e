"""Writing synthetic encoder batches to a rosbag2 recording (mcap or sqlite3 storage).

ROS-free: the bag is written with rosbags and the gear_msgs types read from the .msg files
(:mod:`gear_msgs_py.typestore`), so no built workspace is needed. A recording is never
overwritten unless asked to, and a partial recording is removed if writing fails.

The recording is written into a private directory beside ``out`` and moved into place only
when complete, so an interrupted or failed run leaves neither a partial recording nor (with
``force``) a damaged old one. ``force`` replaces only a recording this module could have
written (:func:`replaceable_problem`): a directory holding ``metadata.yaml`` and the storage
files it names, with encoder topics only, and nothing else.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
import os
from pathlib import Path
import shutil
import stat
import tempfile

import numpy as np

from gear_msgs_py.batch import EncoderBatch, edge_times
from gear_msgs_py.topics import RECORDED_ENCODER_TOPICS
from gear_msgs_py.typestore import ENCODER_INTERVALS, encoder_intervals_record, gear_typestore

STORAGES = ('mcap', 'sqlite3')


class RecordingExistsError(FileExistsError):
    """The output path exists and overwriting was not requested or is not allowed."""


def replaceable_problem(out: Path) -> str | None:
    """Why the existing ``out`` is not a recording :func:`write_bag` may replace, or None.

    Replaceable is exactly what :func:`write_bag` leaves: a real directory (not a symlink)
    whose entries are ``metadata.yaml`` and the regular storage files its
    ``relative_file_paths`` name (plain names, ``.mcap`` or ``.db3``), all topics encoder
    topics. Anything else (a file, a home directory, a bag with other files beside it) is
    refused, so ``--force`` never deletes what a user wrote.

    Args:
        out: An existing path.

    Returns:
        None if ``out`` may be replaced, else a short reason.
    """
    import yaml

    not_ours = 'is not a recording make_bag wrote'
    if out.is_symlink() or not out.is_dir():
        return f'{not_ours} (not a directory)'
    try:
        entries = {e.name: e for e in os.scandir(out)}
        meta_entry = entries.get('metadata.yaml')
        if meta_entry is None or not meta_entry.is_file(follow_symlinks=False):
            return f'{not_ours} (no metadata.yaml)'
        if meta_entry.stat(follow_symlinks=False).st_size > 1_000_000:
            return f'{not_ours} (metadata.yaml too large)'
        meta = yaml.safe_load((out / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        files = [str(f) for f in info['relative_file_paths']]
        topics = {str(t['topic_metadata']['name']) for t in info['topics_with_message_count']}
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as exc:
        return f'{not_ours} (unreadable metadata.yaml: {type(exc).__name__})'
    for name in files:
        entry = entries.get(name)
        if (entry is None or Path(name).name != name or Path(name).suffix not in ('.mcap', '.db3')
                or not stat.S_ISREG(entry.stat(follow_symlinks=False).st_mode)):
            return f'{not_ours} (unexpected storage file list)'
    extra = sorted(set(entries) - {'metadata.yaml', *files})
    if extra:
        more = f' and {len(extra) - 1} more' if len(extra) > 1 else ''
        return f'{not_ours} (it also holds {extra[0][:80]!r}{more})'
    if not topics <= set(RECORDED_ENCODER_TOPICS.values()):
        return f'{not_ours} (topics other than the encoder topics)'
    return None


def _check_replaceable(out: Path, force: bool, shown: str | Path) -> bool:
    """Whether ``out`` exists (and may be replaced); raise if it exists and may not.

    Args:
        out: The absolute output path.
        force: Whether replacing was asked for.
        shown: The path as the caller gave it, for the message.

    Raises:
        RecordingExistsError: ``out`` exists and ``force`` is false, or it is not a
            recording :func:`write_bag` could have written.
    """
    if not os.path.lexists(out):
        return False
    if not force:
        raise RecordingExistsError(f'{shown} exists; not overwriting it (use --force)')
    problem = replaceable_problem(out)
    if problem:
        raise RecordingExistsError(f'{shown} exists and {problem}; not replacing it')
    return True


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
        force: Replace an existing ``out`` if it is a recording this function wrote.
        progress: Optional callable ``progress(n_intervals)`` called after each batch.

    Returns:
        Message counts per topic.

    Raises:
        RecordingExistsError: ``out`` exists and ``force`` is false, or ``out`` is not a
            recording this function could have written (see :func:`replaceable_problem`).
        ValueError: Unknown storage, or a batch that breaks the message contract.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    if storage not in STORAGES:
        raise ValueError(f'storage {storage!r} is not one of {", ".join(STORAGES)}')
    shown = out
    out = Path(os.path.abspath(out))  # a name and a parent even for '.' or 'dir/'
    _check_replaceable(out, force, shown)
    store = gear_typestore()
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    counts = {topic: 0 for topic in RECORDED_ENCODER_TOPICS.values()}
    # A private (0700) directory beside out, on the same file system: the bag is written
    # at staging/<out.name> (the storage file is named after its directory) and renamed
    # into place when complete.
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f'.{out.name[:40]}.', suffix='.partial',
                                    dir=out.parent))
    try:
        tmp = staging / out.name
        with Writer(tmp, version=9, storage_plugin=plugin) as writer:
            conns = {enc: writer.add_connection(topic, ENCODER_INTERVALS, typestore=store)
                     for enc, topic in RECORDED_ENCODER_TOPICS.items()}
            for batch in batches:
                record = encoder_intervals_record(batch, store)
                # Log time: when the batch is complete (its last edge), in rig time.
                t_end = batch.stamp_s + float(np.sum(batch.intervals))
                data = store.serialize_cdr(record, ENCODER_INTERVALS)
                writer.write(conns[batch.encoder_id], int(round(t_end * 1e9)), data)
                counts[RECORDED_ENCODER_TOPICS[batch.encoder_id]] += 1
                if progress is not None:
                    progress(len(batch.intervals))
        if _check_replaceable(out, force, shown):  # again: it may have changed meanwhile
            # The old recording moves into the staging directory (removed below), so at
            # every moment out is either the old recording or the new one.
            os.rename(out, staging / 'replaced')
            try:
                os.rename(tmp, out)
            except BaseException:
                os.rename(staging / 'replaced', out)
                raise
        else:
            os.rename(tmp, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return counts

