"""The ``calibration:`` section of a rig file and its healthy-baseline file.

A rig file written by ``calibrate`` (gear_te_monitor) is a complete rig file with one more
section::

    calibration:
      status: ok                 # ok | poor (poor: the model did not explain the healthy TSA)
      residual: 0.0151           # relative rms misfit of the band-limited healthy TSA
      noise_floor: 0.0159        # what the counter noise alone leaves
      threshold: 0.0318          # residual above which the status is poor
      te_mode: mesh              # TE signal model chosen by the residual
      coupling: normal
      parameters:                # each fitted value (rig-file units) and its 1-sigma
        model.mesh_damping_ratio: {value: 0.94, uncertainty: 0.09}
      operating_point: {pinion_speed_rpm: 1000.02, power: 2714.1}
      recording: {name: healthy.bag, sha256: ...}
      baseline: {file: cal.baseline.npz, sha256: ..., revolutions: 20}
      base_rig: table1.yaml
      warning: ''

The baseline file holds the measured healthy TSA (``tsa``, one revolution, m/s) and what it
was measured on (``lines``, ``pinion_teeth``, ``gear_teeth``, ``pinion_speed_rpm``,
``power``, ``revolutions``). :func:`parse_calibration` validates the section, reads the
baseline (a relative ``file`` is relative to the rig file's directory) and refuses, with one
line naming the file, a baseline that is missing, unreadable, or does not match the rig's
encoder lines and teeth, the section's operating point or its sha256.

A rig moved to another operating point (``rig.with_values``) keeps its calibration, which
still names the operating point the baseline was measured at; whoever builds curves
decides what to do with the difference (gear_te_monitor.curves).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import hashlib
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from gear_rig.schema import RigError
from gear_rig.text import echo

__all__ = [
    "BASELINE_SUFFIX",
    "CALIBRATION_STATUSES",
    "Calibration",
    "FittedParameter",
    "baseline_sha256",
    "parse_calibration",
    "write_baseline",
]

CALIBRATION_STATUSES = ("ok", "poor")
BASELINE_SUFFIX = ".baseline.npz"
_OP_RTOL = 1e-6
"""Relative tolerance of the operating-point match between section and baseline file."""
_BASELINE_FORMAT = 1


@dataclass(frozen=True)
class FittedParameter:
    """One fitted rig value.

    Attributes:
        key: Dotted rig key (``model.mesh_damping_ratio``, ``model.mesh_error_phase_deg``).
        value: Fitted value in the rig file's units.
        uncertainty: One-sigma uncertainty, same unit.
    """

    key: str
    value: float
    uncertainty: float


@dataclass(frozen=True)
class Calibration:
    """A rig's calibration against a healthy recording (``Rig.calibration``).

    Attributes:
        status: ``ok`` or ``poor``; poor is kept visible, never treated as ok.
        residual: Relative rms misfit of the healthy TSA [-].
        noise_floor: Relative rms the counter noise alone leaves [-].
        threshold: Residual above which the status is poor [-].
        te_mode: TE signal model chosen.
        coupling: Coupling chosen.
        parameters: The fitted values with uncertainties.
        pinion_speed_rpm: Operating point the baseline was measured at [rpm].
        power: Load of that operating point [W].
        recording_name: The healthy recording.
        recording_sha256: Its content hash.
        baseline_file: The baseline file as written in the rig file (not compared: the
            location is not the content).
        baseline_sha256: sha256 of the baseline TSA's float64 bytes.
        baseline_revolutions: Revolutions averaged into the baseline.
        base_rig: The rig file the fit started from.
        warning: What did not fit ('' when ok).
        baseline_path: The baseline file, resolved (not compared).
        baseline_tsa: The measured healthy TSA [m/s] (not compared; its hash is).
    """

    status: str
    residual: float
    noise_floor: float
    threshold: float
    te_mode: str
    coupling: str
    parameters: tuple[FittedParameter, ...]
    pinion_speed_rpm: float
    power: float
    recording_name: str
    recording_sha256: str
    baseline_file: str = field(compare=False)
    baseline_sha256: str = ""
    baseline_revolutions: int = 0
    base_rig: str = ""
    warning: str = ""
    baseline_path: str = field(default="", compare=False)
    baseline_tsa: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False,
                                     repr=False)

    @property
    def ok(self) -> bool:
        """True only for status ``ok``."""
        return self.status == "ok"

    def to_dict(self, absolute_baseline: bool = True) -> dict[str, Any]:
        """The section in the file schema.

        Args:
            absolute_baseline: Write the resolved baseline path (a YAML written elsewhere
                still finds it); False writes ``baseline_file`` as read.
        """
        return {
            "status": self.status,
            "residual": self.residual,
            "noise_floor": self.noise_floor,
            "threshold": self.threshold,
            "te_mode": self.te_mode,
            "coupling": self.coupling,
            "parameters": {p.key: {"value": p.value, "uncertainty": p.uncertainty}
                           for p in self.parameters},
            "operating_point": {"pinion_speed_rpm": self.pinion_speed_rpm,
                                "power": self.power},
            "recording": {"name": self.recording_name, "sha256": self.recording_sha256},
            "baseline": {"file": (self.baseline_path if absolute_baseline and
                                  self.baseline_path else self.baseline_file),
                         "sha256": self.baseline_sha256,
                         "revolutions": self.baseline_revolutions},
            "base_rig": self.base_rig,
            "warning": self.warning,
        }

    def fingerprint_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the baseline's location (its content hash stays)."""
        d = self.to_dict()
        d["baseline"] = {k: v for k, v in d["baseline"].items() if k != "file"}
        return d


def baseline_sha256(tsa: np.ndarray) -> str:
    """sha256 of a TSA's float64 little-endian bytes."""
    return hashlib.sha256(np.ascontiguousarray(tsa, dtype="<f8").tobytes()).hexdigest()


def write_baseline(path: str | os.PathLike[str], tsa: np.ndarray, *, lines: int,
                   pinion_teeth: int, gear_teeth: int, pinion_speed_rpm: float,
                   power: float, revolutions: int, rig_id: str = "") -> Path:
    """Write a baseline file (the healthy TSA and what it was measured on).

    ``rig_id`` names the rig (and so its encoders) the baseline belongs to: a graduation
    pattern is a property of one pair of encoders.

    Returns:
        The path written.
    """
    p = Path(path)
    with open(p, "wb") as fh:
        np.savez(fh, format=np.array(_BASELINE_FORMAT),
                 tsa=np.ascontiguousarray(tsa, dtype=np.float64),
                 lines=np.array(int(lines)), pinion_teeth=np.array(int(pinion_teeth)),
                 gear_teeth=np.array(int(gear_teeth)),
                 pinion_speed_rpm=np.array(float(pinion_speed_rpm)),
                 power=np.array(float(power)), revolutions=np.array(int(revolutions)),
                 rig_id=np.array(str(rig_id)))
    return p


def _mapping(raw: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(raw, Mapping):
        raise RigError(f"{where} must be a mapping, got {type(raw).__name__}")
    return raw


def _number(m: Mapping[str, Any], key: str, where: str, positive: bool = False) -> float:
    if key not in m:
        raise RigError(f"{where}.{key}: missing key")
    v = m[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise RigError(f"{where}.{key} = {echo(v)} must be a finite number")
    if v < 0 or (positive and v == 0):
        raise RigError(f"{where}.{key} = {echo(v)} must be {'> 0' if positive else '>= 0'}")
    return float(v)


def _text(m: Mapping[str, Any], key: str, where: str, choices: tuple[str, ...] = (),
          empty: bool = False) -> str:
    if key not in m:
        if empty:
            return ""
        raise RigError(f"{where}.{key}: missing key")
    v = m[key]
    if v is None and empty:
        return ""
    if not isinstance(v, str) or (not empty and not v.strip()):
        raise RigError(f"{where}.{key} = {echo(v)} must be a non-empty string")
    if choices and v not in choices:
        raise RigError(f"{where}.{key} = {echo(v)} must be one of {', '.join(choices)}")
    return v


_KEYS = ("status", "residual", "noise_floor", "threshold", "te_mode", "coupling",
         "parameters", "operating_point", "recording", "baseline", "base_rig", "warning")


def parse_calibration(raw: Any, src: str, *, lines: int, pinion_teeth: int,
                      gear_teeth: int, rig_id: str = "") -> Calibration:
    """Validate a ``calibration:`` section and read its baseline file.

    Args:
        raw: The section as loaded from YAML.
        src: The rig file (a relative baseline is relative to its directory; ``<dict>``:
            the working directory).
        lines: The rig's encoder lines.
        pinion_teeth: The rig's N1.
        gear_teeth: The rig's N2.
        rig_id: The rig's id; a baseline that names another rig (other encoders) is refused.

    Raises:
        RigError: One line naming the rig file (and the baseline file where it is the
            problem).
    """
    from gear_rig.schema import COUPLINGS, TE_MODES

    where = f"{src}: calibration"
    m = _mapping(raw, where)
    unknown = [k for k in m if k not in _KEYS]
    if unknown:
        raise RigError(f"{where}.{unknown[0]}: unknown key (allowed: {', '.join(_KEYS)})")
    status = _text(m, "status", where, CALIBRATION_STATUSES)
    params_raw = _mapping(m.get("parameters", {}), f"{where}.parameters")
    params = []
    for key, entry in params_raw.items():
        e = _mapping(entry, f"{where}.parameters.{key}")
        value = e.get("value")
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise RigError(f"{where}.parameters.{key}.value = {echo(value)} must be a finite "
                           "number")
        params.append(FittedParameter(str(key), float(value),
                                      _number(e, "uncertainty", f"{where}.parameters.{key}")))
    op = _mapping(m.get("operating_point"), f"{where}.operating_point")
    rec = _mapping(m.get("recording"), f"{where}.recording")
    bl = _mapping(m.get("baseline"), f"{where}.baseline")
    revs = bl.get("revolutions")
    if isinstance(revs, bool) or not isinstance(revs, int) or revs < 1:
        raise RigError(f"{where}.baseline.revolutions = {echo(revs)} must be an integer >= 1")
    cal = Calibration(
        status=status,
        residual=_number(m, "residual", where),
        noise_floor=_number(m, "noise_floor", where),
        threshold=_number(m, "threshold", where),
        te_mode=_text(m, "te_mode", where, TE_MODES),
        coupling=_text(m, "coupling", where, COUPLINGS),
        parameters=tuple(params),
        pinion_speed_rpm=_number(op, "pinion_speed_rpm", f"{where}.operating_point", True),
        power=_number(op, "power", f"{where}.operating_point", True),
        recording_name=_text(rec, "name", f"{where}.recording"),
        recording_sha256=_text(rec, "sha256", f"{where}.recording"),
        baseline_file=_text(bl, "file", f"{where}.baseline"),
        baseline_sha256=_text(bl, "sha256", f"{where}.baseline"),
        baseline_revolutions=int(revs),
        base_rig=_text(m, "base_rig", where, empty=True),
        warning=_text(m, "warning", where, empty=True),
    )
    base_dir = Path(src).parent if src and not src.startswith("<") else Path.cwd()
    path = Path(cal.baseline_file).expanduser()
    if not path.is_absolute():
        path = base_dir / path
    tsa = _read_baseline(path, cal, src, lines=lines, pinion_teeth=pinion_teeth,
                         gear_teeth=gear_teeth, rig_id=rig_id)
    object.__setattr__(cal, "baseline_path", str(path.resolve()))
    object.__setattr__(cal, "baseline_tsa", tsa)
    return cal


def _read_baseline(path: Path, cal: Calibration, src: str, *, lines: int,
                   pinion_teeth: int, gear_teeth: int, rig_id: str = "") -> np.ndarray:
    """The baseline TSA of ``path``, checked against the rig and the section."""
    head = f"{src}: calibration baseline {path}"
    if not path.is_file():
        raise RigError(f"{head}: missing (the calibrated rig needs its healthy baseline)")
    try:
        with np.load(path, allow_pickle=False) as data:
            items = {k: data[k] for k in data.files}
    except Exception as exc:  # noqa: BLE001 - np.load: OSError, ValueError, BadZipFile...
        raise RigError(f"{head}: unreadable ({type(exc).__name__}: {exc})") from None
    need = ("format", "tsa", "lines", "pinion_teeth", "gear_teeth", "pinion_speed_rpm",
            "power", "revolutions")
    missing = [k for k in need if k not in items]
    if missing or int(items["format"]) != _BASELINE_FORMAT:
        raise RigError(f"{head}: not a baseline file of format {_BASELINE_FORMAT}"
                       + (f" (no {missing[0]})" if missing else ""))
    tsa = np.asarray(items["tsa"], dtype=np.float64)
    if int(items["lines"]) != lines or tsa.shape != (lines,):
        raise RigError(f"{head}: measured with {int(items['lines'])} encoder lines "
                       f"({tsa.size} samples), the rig has {lines}")
    owner = str(items["rig_id"]) if "rig_id" in items else ""
    if owner and rig_id and owner != rig_id:
        raise RigError(f"{head}: measured on rig {echo(owner)} (other encoders), the rig is "
                       f"{echo(rig_id)}")
    if (int(items["pinion_teeth"]), int(items["gear_teeth"])) != (pinion_teeth, gear_teeth):
        raise RigError(f"{head}: measured on {int(items['pinion_teeth'])}/"
                       f"{int(items['gear_teeth'])} teeth, the rig has "
                       f"{pinion_teeth}/{gear_teeth}")
    for name, ref in (("pinion_speed_rpm", cal.pinion_speed_rpm), ("power", cal.power)):
        got = float(items[name])
        if not math.isclose(got, ref, rel_tol=_OP_RTOL):
            raise RigError(f"{head}: measured at {name} = {got:g}, the calibration says "
                           f"{ref:g}")
    if baseline_sha256(tsa) != cal.baseline_sha256:
        raise RigError(f"{head}: content does not match calibration.baseline.sha256 (the "
                       "file was replaced or changed)")
    if not np.all(np.isfinite(tsa)):
        raise RigError(f"{head}: the TSA holds non-finite samples")
    return tsa
