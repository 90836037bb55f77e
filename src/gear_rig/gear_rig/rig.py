"""Rig description: the YAML file that describes one gearbox, and its validated dataclasses.

The YAML file is a human edge (contract.md, "Rig description"): angles are given in degrees
in keys ending in ``_deg``, everything else in SI units. Inside Python every angle is in
radians and the ``_deg`` suffix is dropped (``helix_angle_deg: 15`` becomes
``rig.tooth.helix_angle == 0.2618``).

The paper's Table 1 rig (model.md section 1) ships as package data and is the default::

    from gear_rig.rig import load_rig
    rig = load_rig()                  # rigs/table1.yaml
    faster = rig.with_values({"operation.pinion_speed_rpm": 1500.0})

The schema, its presets and the validation rules (``RigError``, :class:`RigWarning`) are in
:mod:`gear_rig.schema`; ``PRESETS``, ``RigError`` and ``RigWarning`` are re-exported here.

No rclpy import: this module is usable from plain pytest.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
import hashlib
from importlib import resources
import json
import math
from pathlib import Path
from typing import Any

import yaml

from gear_rig.calibration import Calibration, parse_calibration
from gear_rig.geometry import Geometry
from gear_rig.schema import (
    PRESETS,
    RigError,
    RigWarning,
    check_consistency,
    read_rig_yaml,
    require_number,
    validate_rig_mapping,
)

__all__ = [
    "PRESETS",
    "Calibration",
    "Encoder",
    "GearBody",
    "Material",
    "ModelOptions",
    "Operation",
    "Rig",
    "RigError",
    "RigWarning",
    "Tooth",
    "default_rig_path",
    "load_rig",
    "rig_from_dict",
]

DEFAULT_RIG_FILE = "table1.yaml"


# --------------------------------------------------------------------------------------
# Dataclasses
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Tooth:
    """Tooth geometry common to pinion and gear (model.md section 1).

    Attributes:
        normal_module: m_n [m].
        normal_pressure_angle: alpha_n [rad].
        helix_angle: beta on the pitch cylinder [rad]; 0 gives a spur pair.
        face_width: b [m].
        addendum_coeff: tip radius r_a = r + addendum_coeff * m_n [-].
        dedendum_coeff: root radius r_f = r - dedendum_coeff * m_n [-].
    """

    normal_module: float
    normal_pressure_angle: float
    helix_angle: float
    face_width: float
    addendum_coeff: float
    dedendum_coeff: float


@dataclass(frozen=True)
class Material:
    """Elastic material of both wheels.

    Attributes:
        youngs_modulus: E [Pa].
        poisson_ratio: nu [-], 0 < nu < 0.5.
    """

    youngs_modulus: float
    poisson_ratio: float

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class GearBody:
    """One wheel: tooth count and the lumped parameters of the 6-DOF model (section 4).

    Attributes:
        teeth: Number of teeth N.
        bore_radius: Bore ("internal") radius r_int [m], used in Sainsot's h_fi = r_f/r_int.
        mass: Mass [kg].
        inertia: Polar moment of inertia [kg m^2].
        bearing_radial_stiffness: K_y [N/m].
        bearing_axial_stiffness: K_z [N/m].
    """

    teeth: int
    bore_radius: float
    mass: float
    inertia: float
    bearing_radial_stiffness: float
    bearing_axial_stiffness: float


@dataclass(frozen=True)
class Operation:
    """Operating point.

    Attributes:
        pinion_speed_rpm: Pinion speed n_p [rpm].
        power: Transmitted power P [W].
    """

    pinion_speed_rpm: float
    power: float


@dataclass(frozen=True)
class ModelOptions:
    """Modelling choices (model.md sections 2-4 and 9).

    Attributes:
        preset: ``paper`` or ``physical``; the source of te_mode/damping defaults.
        te_mode: Simulated TE signal, ``mesh`` or ``kinematic`` (section 4.5).
        coupling: ``normal`` (corrected, section 4.3) or ``paper`` (as printed).
        mesh_damping_ratio: zeta_m [-], >= 0.
        bearing_damping_ratio: zeta_b [-], >= 0.
        mesh_error_amplitude: e0 [m], >= 0.
        mesh_error_phase: phi_e [rad].
        crack_path_angle: upsilon, crack direction to the tooth centre line [rad].
        limit_line: ``parallel`` or ``to_tip`` (section 2, crack model).
        contact_span: Contact-zone length override [rad], or None for eps_gamma * w.
    """

    preset: str
    te_mode: str
    coupling: str
    mesh_damping_ratio: float
    bearing_damping_ratio: float
    mesh_error_amplitude: float
    mesh_error_phase: float
    crack_path_angle: float
    limit_line: str
    contact_span: float | None


@dataclass(frozen=True)
class Encoder:
    """Shaft encoder and its counter (model.md section 5); one per shaft, same type.

    Attributes:
        lines: Pulses per revolution.
        clock_hz: Counter timer clock [Hz].
        clock_ppm: Timer clock frequency offset [ppm].
        jitter_s: rms edge timing jitter [s].
        graduation_error: rms line-position (graduation) error [rad].
        index_offset: Angle from the pinion encoder's index mark to the reference of tooth 1
            (the start of its contact zone, model.md section 1) [rad], in [0, 2 pi); the
            YAML key is ``encoder.index_offset_deg`` (degrees, default 0).
    """

    lines: int
    clock_hz: float
    clock_ppm: float
    jitter_s: float
    graduation_error: float
    index_offset: float = 0.0


@dataclass(frozen=True)
class Rig:
    """A validated rig description. Build it with :func:`load_rig` or :func:`rig_from_dict`.

    Attributes:
        gearbox_name: Human-readable name, used in diagnostics ("gear_te_monitor: <name>").
        rig_id: Identifier, used as the diagnostic hardware_id.
        tooth: Tooth geometry.
        material: Material.
        pinion: Pinion (driver) body.
        gear: Gear (driven) body.
        operation: Operating point.
        model: Modelling options.
        encoder: Encoder description.
        calibration: The calibration against a healthy recording
            (:class:`gear_rig.calibration.Calibration`), None for a rig file without one.
            It enters the fingerprint (calibrated curves get their own cache key).
        source: File the rig came from, or ``'<dict>'``; excluded from equality and from
            the fingerprint.
    """

    gearbox_name: str
    rig_id: str
    tooth: Tooth
    material: Material
    pinion: GearBody
    gear: GearBody
    operation: Operation
    model: ModelOptions
    encoder: Encoder
    calibration: Calibration | None = None
    source: str = field(default="<dict>", compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The rig in the YAML schema (degrees in ``_deg`` keys), with every model key explicit.

        ``rig_from_dict(rig.to_dict()) == rig``. Degrees are rounded to 10 decimals so that
        values typed in degrees come back exactly. A calibrated rig's ``calibration``
        section names its baseline file by its resolved path, so the YAML stays loadable
        wherever it is written.
        """
        d = self._plain_dict()
        if self.calibration is not None:
            d["calibration"] = self.calibration.to_dict()
        return d

    def _plain_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the calibration section."""
        t, m, op, mo, enc = self.tooth, self.material, self.operation, self.model, self.encoder
        return {
            "gearbox_name": self.gearbox_name,
            "rig_id": self.rig_id,
            "tooth": {
                "normal_module": t.normal_module,
                "normal_pressure_angle_deg": _deg(t.normal_pressure_angle),
                "helix_angle_deg": _deg(t.helix_angle),
                "face_width": t.face_width,
                "addendum_coeff": t.addendum_coeff,
                "dedendum_coeff": t.dedendum_coeff,
            },
            "material": {"youngs_modulus": m.youngs_modulus, "poisson_ratio": m.poisson_ratio},
            "pinion": _body_dict(self.pinion),
            "gear": _body_dict(self.gear),
            "operation": {"pinion_speed_rpm": op.pinion_speed_rpm, "power": op.power},
            "model": {
                "preset": mo.preset,
                "te_mode": mo.te_mode,
                "coupling": mo.coupling,
                "mesh_damping_ratio": mo.mesh_damping_ratio,
                "bearing_damping_ratio": mo.bearing_damping_ratio,
                "mesh_error_amplitude": mo.mesh_error_amplitude,
                "mesh_error_phase_deg": _deg(mo.mesh_error_phase),
                "crack_path_angle_deg": _deg(mo.crack_path_angle),
                "limit_line": mo.limit_line,
                "contact_span_deg": None if mo.contact_span is None else _deg(mo.contact_span),
            },
            "encoder": {
                "lines": enc.lines,
                "clock_hz": enc.clock_hz,
                "clock_ppm": enc.clock_ppm,
                "jitter_s": enc.jitter_s,
                "graduation_error": enc.graduation_error,
                # Written only when set, so the fingerprints (curve cache keys) of rigs
                # without an offset are those they had before the key existed.
                **({"index_offset_deg": _deg(enc.index_offset)} if enc.index_offset else {}),
            },
        }

    def to_yaml(self) -> str:
        """The rig as YAML text in the file schema (loadable by :func:`load_rig`)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=False)

    @cached_property
    def _fingerprint(self) -> str:
        d = self._plain_dict()
        if self.calibration is not None:
            d["calibration"] = self.calibration.fingerprint_dict()
        text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def fingerprint(self) -> str:
        """sha256 hex digest of the canonical JSON of :meth:`to_dict` (for cache keys).

        Independent of the source path and of key order; changes with any value, the
        calibration section included (by its baseline's content hash, not its location).
        """
        return self._fingerprint

    def with_values(self, values: Mapping[str, Any] | None = None, **kwargs: Any) -> Rig:
        """A validated copy with some values replaced, addressed by dotted field names.

        Setting ``model.preset`` also resets te_mode and the damping ratios to the preset's
        values unless those keys are given too. Keys may use the YAML names
        (``"tooth.helix_angle_deg": 12``, degrees) or the attribute names
        (``"tooth.helix_angle": 0.21``, radians); top-level keys have no dot
        (``"gearbox_name"``). Keyword arguments use ``__`` for the dot:
        ``rig.with_values(operation__pinion_speed_rpm=900)``.

        Raises:
            RigError: unknown field or invalid resulting rig.
        """
        updates = dict(values or {})
        updates.update({k.replace("__", "."): v for k, v in kwargs.items()})
        d = self.to_dict()
        d["encoder"].setdefault("index_offset_deg", 0.0)  # omitted by to_dict when 0
        new_preset = updates.get("model.preset")
        if isinstance(new_preset, str) and new_preset in PRESETS:
            # A changed preset re-supplies its defaults unless they are given explicitly.
            for name, value in PRESETS[new_preset].items():
                if f"model.{name}" not in updates:
                    d["model"][name] = value
        for key, value in updates.items():
            parts = key.split(".")
            if len(parts) == 1:
                if key not in d or isinstance(d[key], dict):
                    raise RigError(f"{self.source}: {key}: unknown field")
                d[key] = value
                continue
            if len(parts) != 2 or parts[0] not in d or not isinstance(d[parts[0]], dict):
                raise RigError(f"{self.source}: {key}: unknown field")
            section, name = parts
            sec = d[section]
            if name in sec:
                sec[name] = value
            elif name + "_deg" in sec:
                sec[name + "_deg"] = None if value is None else _deg(require_number(
                    value, f"{self.source}: {key}"))
            else:
                raise RigError(f"{self.source}: {key}: unknown field")
        return rig_from_dict(d, source=self.source)

    def replace(self, **dotted: Any) -> Rig:
        """Alias of :meth:`with_values` with ``__`` for the dot in keyword names."""
        return self.with_values(None, **dotted)

    @cached_property
    def geometry(self) -> Geometry:
        """The derived :class:`gear_rig.geometry.Geometry`, computed once per rig.

        ``geometry.py`` imports this module for type annotations only, so the two form no
        import cycle; a rig is immutable, so its geometry never goes out of date.
        """
        return Geometry.from_rig(self)


def _deg(x: float) -> float:
    return round(math.degrees(x), 10)


def _body_dict(g: GearBody) -> dict[str, Any]:
    return {
        "teeth": g.teeth,
        "bore_radius": g.bore_radius,
        "mass": g.mass,
        "inertia": g.inertia,
        "bearing_radial_stiffness": g.bearing_radial_stiffness,
        "bearing_axial_stiffness": g.bearing_axial_stiffness,
    }


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------


def default_rig_path() -> Path:
    """Path of the packaged default rig, the paper's Table 1 (``gear_rig/rigs/table1.yaml``)."""
    return Path(str(resources.files("gear_rig").joinpath("rigs").joinpath(DEFAULT_RIG_FILE)))


def load_rig(path: str | Path | None = None) -> Rig:
    """Load and validate a rig YAML file.

    Args:
        path: YAML file; None loads :func:`default_rig_path`.

    Returns:
        The validated :class:`Rig`, with ``source`` set to the path.

    Raises:
        RigError: unreadable file, malformed YAML or an invalid field.
    """
    p = Path(path) if path is not None else default_rig_path()
    return rig_from_dict(read_rig_yaml(p), source=str(p))


def rig_from_dict(d: Mapping[str, Any], source: str = "<dict>") -> Rig:
    """Build and validate a :class:`Rig` from a mapping in the YAML schema.

    Args:
        d: Mapping as loaded from the YAML file (degrees in ``_deg`` keys).
        source: Name used in error messages and stored as ``Rig.source``.

    Returns:
        The validated rig.

    Raises:
        RigError: the first problem found, as ``"<source>: <section>.<key> = <value> <why>"``.
    """
    src = str(source)
    v = validate_rig_mapping(d, src)
    rig = Rig(gearbox_name=v["gearbox_name"], rig_id=v["rig_id"], tooth=Tooth(**v["tooth"]),
              material=Material(**v["material"]), pinion=GearBody(**v["pinion"]),
              gear=GearBody(**v["gear"]), operation=Operation(**v["operation"]),
              model=ModelOptions(**v["model"]), encoder=Encoder(**v["encoder"]), source=src)
    check_consistency(rig)
    if d.get("calibration") is not None:
        cal = parse_calibration(d["calibration"], src, lines=rig.encoder.lines,
                                pinion_teeth=rig.pinion.teeth, gear_teeth=rig.gear.teeth,
                                rig_id=rig.rig_id)
        rig = Rig(**{f: getattr(rig, f) for f in ("gearbox_name", "rig_id", "tooth",
                                                   "material", "pinion", "gear",
                                                   "operation", "model", "encoder")},
                  calibration=cal, source=src)
    return rig
