"""The calibrated rig file that ``calibrate`` writes, and its report (ROS-free).

:func:`write_calibrated_rig` writes ``CAL.yaml`` (the fitted rig, every key explicit, plus
the ``calibration:`` section of :func:`calibration_section`) and ``CAL.baseline.npz`` beside
it (:func:`baseline_path_for`, the measured healthy TSA), then loads the YAML back through
:func:`gear_rig.rig.load_rig` so a file that would be refused is never left behind
unnoticed. The section's keys are documented in :mod:`gear_rig.calibration`; the JSON report
of ``calibrate`` has the same keys at its top level.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gear_rig.calibration import baseline_sha256

if TYPE_CHECKING:
    from gear_te_monitor.calibration import CalibrationResult, HealthyBaseline

__all__ = ['baseline_path_for', 'calibration_section', 'content_sha256',
           'write_calibrated_rig']


def content_sha256(path: str | os.PathLike[str]) -> str:
    """sha256 of a recording's content: a file's bytes, or a directory's files in order.

    For a directory (a rosbag2 bag) every regular file below it is hashed with its relative
    path, in sorted order, so the hash names the content, not the location.
    """
    p = Path(path)
    h = hashlib.sha256()
    files = [p] if p.is_file() else sorted(f for f in p.rglob('*') if f.is_file())
    for f in files:
        if p.is_dir():
            h.update(str(f.relative_to(p)).encode('utf-8') + b'\0')
        with open(f, 'rb') as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b''):
                h.update(chunk)
    return h.hexdigest()


def calibration_section(result: CalibrationResult, baseline: HealthyBaseline,
                        baseline_file: str, recording_name: str, recording_sha: str,
                        base_source: str = '') -> dict[str, Any]:
    """The ``calibration:`` section of the rig file (also the JSON report's top level).

    Args:
        result: The fit.
        baseline: The healthy TSA behind it.
        baseline_file: The baseline file's name, relative to the rig file.
        recording_name: Name of the healthy recording.
        recording_sha: :func:`content_sha256` of it.
        base_source: The base rig file.
    """
    op = result.rig.operation
    return {
        'status': result.status,
        'residual': round(result.residual, 6),
        'noise_floor': round(result.noise_floor, 6),
        'threshold': round(result.threshold, 6),
        'te_mode': result.te_mode,
        'coupling': result.coupling,
        'parameters': {k: {'value': float(result.values[k]),
                           'uncertainty': float(result.uncertainties[k])}
                       for k in result.values},
        'operating_point': {'pinion_speed_rpm': float(op.pinion_speed_rpm),
                            'power': float(op.power)},
        'recording': {'name': recording_name, 'sha256': recording_sha},
        'baseline': {'file': baseline_file, 'sha256': baseline_sha256(baseline.tsa),
                     'revolutions': int(baseline.revolutions)},
        'base_rig': base_source or '<default>',
        'warning': result.warning,
    }


def baseline_path_for(out_yaml: str | os.PathLike[str]) -> Path:
    """The baseline file written beside a calibrated rig file.

    ``CAL.yaml`` -> ``CAL.baseline.npz``.
    """
    from gear_rig.calibration import BASELINE_SUFFIX

    p = Path(out_yaml)
    return p.with_name(p.stem + BASELINE_SUFFIX)


def write_calibrated_rig(out_yaml: str | os.PathLike[str], result: CalibrationResult,
                         baseline: HealthyBaseline, recording: str | os.PathLike[str],
                         base_source: str = '') -> tuple[Path, Path, dict[str, Any]]:
    """Write the calibrated rig file and its baseline beside it; check it loads back.

    The YAML is the fitted rig (every key explicit, :meth:`Rig.to_dict`) plus the
    ``calibration:`` section, whose ``baseline.file`` is the baseline's name relative to the
    YAML, so the pair can be moved together.

    Returns:
        (yaml path, baseline path, the calibration section).

    Raises:
        gear_rig.rig.RigError: The written file does not load back (a bug, not bad input).
    """
    import yaml

    from gear_rig.calibration import write_baseline
    from gear_rig.rig import load_rig

    out = Path(out_yaml)
    bl_path = baseline_path_for(out)
    rig = result.rig
    write_baseline(bl_path, baseline.tsa, lines=rig.encoder.lines,
                   pinion_teeth=rig.pinion.teeth, gear_teeth=rig.gear.teeth,
                   pinion_speed_rpm=rig.operation.pinion_speed_rpm, power=rig.operation.power,
                   revolutions=baseline.revolutions, rig_id=rig.rig_id)
    rec = Path(recording)
    section = calibration_section(result, baseline, bl_path.name, rec.name,
                                  content_sha256(rec), base_source)
    doc = rig.to_dict()
    doc['calibration'] = section
    header = (f'# Calibrated rig: {rig.gearbox_name} fitted by `calibrate` to the healthy '
              f'recording {rec.name}.\n# Status {result.status}, residual '
              f'{result.residual:.4f} (noise floor {result.noise_floor:.4f}). The baseline '
              f'TSA is {bl_path.name}, beside this file.\n')
    tmp = out.with_name(f'.{out.name}.tmp')
    tmp.write_text(header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False),
                   encoding='utf-8')
    os.replace(tmp, out)
    load_rig(out)
    return out, bl_path, section
