"""Rig description: the YAML file that describes one gearbox, and its validated dataclasses.

The YAML file is a human edge (contract.md, "Rig description"): angles are given in degrees
in keys ending in ``_deg``, everything else in SI units. Inside Python every angle is in
radians and the ``_deg`` suffix is dropped (``helix_angle_deg: 15`` becomes
``rig.tooth.helix_angle == 0.2618``).

The paper's Table 1 rig (model.md section 1) ships as package data and is the default::

    from gear_rig.rig import load_rig
    rig = load_rig()                  # rigs/table1.yaml
    faster = rig.with_values({"operation.pinion_speed_rpm": 1500.0})

Validation on load (``RigError``, a ``ValueError``, naming the file and the dotted field):
unknown and missing keys, types, ranges, a transverse contact ratio of at least 1, no
involute interference, root circle outside the base circle (the stiffness model of
model.md section 2 extends the involute down to the root circle). Parameters outside the
validity range of Sainsot's fillet formula only warn (:class:`RigWarning`).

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
import re
from typing import Any
import warnings

import yaml

from gear_rig.geometry import Geometry

__all__ = [
    "PRESETS",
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

#: Model presets (model.md section 9). ``paper`` reproduces the paper's indicator ranges;
#: ``physical`` uses a realistic damping ratio and the eq.-17 kinematic TE signal. Explicit
#: keys in the ``model`` section override the preset.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"te_mode": "mesh", "mesh_damping_ratio": 1.0, "bearing_damping_ratio": 1.0},
    "physical": {"te_mode": "kinematic", "mesh_damping_ratio": 0.07,
                 "bearing_damping_ratio": 0.07},
}

TE_MODES = ("mesh", "kinematic")
COUPLINGS = ("normal", "paper")
LIMIT_LINES = ("parallel", "to_tip")

# Validity range of Sainsot et al. (2004), model.md section 2.
SAINSOT_H_FI = (1.4, 7.0)
SAINSOT_THETA_F = (0.01, 0.12)


class RigError(ValueError):
    """A rig description is invalid. The message names the file and the dotted field."""


class RigWarning(UserWarning):
    """A rig is valid but outside a model's validity range (e.g. Sainsot's fillet formula)."""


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
    """

    lines: int
    clock_hz: float
    clock_ppm: float
    jitter_s: float
    graduation_error: float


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
    source: str = field(default="<dict>", compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The rig in the YAML schema (degrees in ``_deg`` keys), with every model key explicit.

        ``rig_from_dict(rig.to_dict()) == rig``. Degrees are rounded to 10 decimals so that
        values typed in degrees come back exactly.
        """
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
            },
        }

    def to_yaml(self) -> str:
        """The rig as YAML text in the file schema (loadable by :func:`load_rig`)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=False)

    @cached_property
    def _fingerprint(self) -> str:
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def fingerprint(self) -> str:
        """sha256 hex digest of the canonical JSON of :meth:`to_dict` (for cache keys).

        Independent of the source path and of key order; changes with any value.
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
                sec[name + "_deg"] = None if value is None else _deg(_require_number(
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


class _RigLoader(yaml.SafeLoader):
    """SafeLoader that also reads ``68.9e9`` as a float (YAML 1.2 float syntax).

    PyYAML follows YAML 1.1, where an exponent needs a sign and a mantissa needs a dot, so
    ``68.9e9`` or ``1e-5`` would load as strings.
    """


_FLOAT_RE = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_RigLoader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_RigLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE,
                                 list("-+0123456789."))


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
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise RigError(f"{p}: cannot read rig file ({exc.strerror or exc})") from exc
    try:
        data = yaml.load(text, Loader=_RigLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise RigError(f"{p}: malformed YAML ({exc})") from exc
    return rig_from_dict(data, source=str(p))


# Field specifications: name -> (kind, check). Kinds: "float", "int", "str", "choice",
# "angle" (YAML degrees -> rad), "opt_angle" (None allowed).
_Check = tuple[str, Any]


def _pos(v: float) -> str | None:
    return None if v > 0 else "must be > 0"


def _nonneg(v: float) -> str | None:
    return None if v >= 0 else "must be >= 0"


def _range(lo: float, hi: float, lo_incl: bool = False, hi_incl: bool = False):
    def check(v: float) -> str | None:
        ok_lo = v >= lo if lo_incl else v > lo
        ok_hi = v <= hi if hi_incl else v < hi
        if ok_lo and ok_hi:
            return None
        return f"must be in {'[' if lo_incl else '('}{lo:g}, {hi:g}{']' if hi_incl else ')'}"
    return check


def _any(v: float) -> str | None:
    return None


_TOOTH = {
    "normal_module": ("float", _pos),
    "normal_pressure_angle_deg": ("angle", _range(0.0, 45.0)),
    "helix_angle_deg": ("angle", _range(0.0, 45.0, lo_incl=True)),
    "face_width": ("float", _pos),
    "addendum_coeff": ("float", _pos),
    "dedendum_coeff": ("float", _pos),
}
_MATERIAL = {
    "youngs_modulus": ("float", _pos),
    "poisson_ratio": ("float", _range(0.0, 0.5)),
}
_BODY = {
    "teeth": ("int", lambda v: None if v >= 5 else "must be >= 5"),
    "bore_radius": ("float", _pos),
    "mass": ("float", _pos),
    "inertia": ("float", _pos),
    "bearing_radial_stiffness": ("float", _pos),
    "bearing_axial_stiffness": ("float", _pos),
}
_OPERATION = {
    "pinion_speed_rpm": ("float", _pos),
    "power": ("float", _pos),
}
_MODEL = {
    "preset": ("choice", tuple(PRESETS)),
    "te_mode": ("choice", TE_MODES),
    "coupling": ("choice", COUPLINGS),
    "mesh_damping_ratio": ("float", _nonneg),
    "bearing_damping_ratio": ("float", _nonneg),
    "mesh_error_amplitude": ("float", _nonneg),
    "mesh_error_phase_deg": ("angle", _range(-360.0, 360.0, True, True)),
    "crack_path_angle_deg": ("angle", _range(0.0, 90.0)),
    "limit_line": ("choice", LIMIT_LINES),
    "contact_span_deg": ("opt_angle", _range(0.0, 360.0)),
}
_MODEL_DEFAULTS: dict[str, Any] = {
    "coupling": "normal",
    "mesh_error_amplitude": 1.0e-5,
    "mesh_error_phase_deg": 0.0,
    "crack_path_angle_deg": 45.0,
    "limit_line": "parallel",
    "contact_span_deg": None,
}
_ENCODER = {
    "lines": ("int", _pos),
    "clock_hz": ("float", _pos),
    "clock_ppm": ("float", _range(-1.0e6, 1.0e6)),
    "jitter_s": ("float", _nonneg),
    "graduation_error": ("float", _nonneg),
}
_ENCODER_DEFAULTS: dict[str, Any] = {"graduation_error": 0.0}
_SECTIONS = ("tooth", "material", "pinion", "gear", "operation", "model", "encoder")
_TOP = ("gearbox_name", "rig_id", *_SECTIONS)


def _require_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RigError(f"{where} = {value!r} must be a number")
    return float(value)


def _parse_section(
    raw: Any, spec: Mapping[str, _Check], name: str, src: str,
    defaults: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Check one YAML section against its spec; return attribute-name -> SI value."""
    if not isinstance(raw, Mapping):
        raise RigError(f"{src}: {name} must be a mapping, got {type(raw).__name__}")
    unknown = [k for k in raw if k not in spec]
    if unknown:
        raise RigError(f"{src}: {name}.{unknown[0]}: unknown key "
                       f"(allowed: {', '.join(spec)})")
    defaults = defaults or {}
    out: dict[str, Any] = {}
    for key, (kind, check) in spec.items():
        where = f"{src}: {name}.{key}"
        if key in raw:
            value = raw[key]
        elif key in defaults:
            value = defaults[key]
        else:
            raise RigError(f"{where}: missing key")
        attr = key[:-4] if kind in ("angle", "opt_angle") else key
        if kind == "choice":
            if not isinstance(value, str) or value not in check:
                raise RigError(f"{where} = {value!r} must be one of {', '.join(check)}")
            out[attr] = value
            continue
        if kind == "str":
            if not isinstance(value, str) or not value.strip():
                raise RigError(f"{where} = {value!r} must be a non-empty string")
            out[attr] = value
            continue
        if kind == "opt_angle" and value is None:
            out[attr] = None
            continue
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise RigError(f"{where} = {value!r} must be an integer")
            num: float = value
        else:
            num = _require_number(value, where)
            if not math.isfinite(num):
                raise RigError(f"{where} = {value!r} must be finite")
        problem = check(num)
        if problem:
            raise RigError(f"{where} = {value!r} {problem}")
        out[attr] = math.radians(num) if kind in ("angle", "opt_angle") else num
    return out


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
    if not isinstance(d, Mapping):
        raise RigError(f"{src}: a rig description must be a mapping, got {type(d).__name__}")
    unknown = [k for k in d if k not in _TOP]
    if unknown:
        raise RigError(f"{src}: {unknown[0]}: unknown key (allowed: {', '.join(_TOP)})")
    for key in ("gearbox_name", "rig_id"):
        if key not in d:
            raise RigError(f"{src}: {key}: missing key")
        if not isinstance(d[key], str) or not d[key].strip():
            raise RigError(f"{src}: {key} = {d[key]!r} must be a non-empty string")
    for key in _SECTIONS:
        if key not in d and key != "model":
            raise RigError(f"{src}: {key}: missing section")

    tooth = Tooth(**_parse_section(d["tooth"], _TOOTH, "tooth", src))
    material = Material(**_parse_section(d["material"], _MATERIAL, "material", src))
    pinion = GearBody(**_parse_section(d["pinion"], _BODY, "pinion", src))
    gear = GearBody(**_parse_section(d["gear"], _BODY, "gear", src))
    operation = Operation(**_parse_section(d["operation"], _OPERATION, "operation", src))

    raw_model = d.get("model") or {}
    preset = raw_model.get("preset", "paper") if isinstance(raw_model, Mapping) else "paper"
    model_defaults = dict(_MODEL_DEFAULTS, preset="paper")
    if isinstance(preset, str) and preset in PRESETS:
        model_defaults.update(PRESETS[preset])
    model = ModelOptions(**_parse_section(raw_model, _MODEL, "model", src, model_defaults))
    encoder = Encoder(**_parse_section(d["encoder"], _ENCODER, "encoder", src,
                                       _ENCODER_DEFAULTS))

    rig = Rig(gearbox_name=d["gearbox_name"], rig_id=d["rig_id"], tooth=tooth,
              material=material, pinion=pinion, gear=gear, operation=operation, model=model,
              encoder=encoder, source=src)
    _check_consistency(rig)
    return rig


def _check_consistency(rig: Rig) -> None:
    """Cross-field checks that need the derived geometry (model.md sections 1-2)."""
    src = rig.source
    max_teeth = max(rig.pinion.teeth, rig.gear.teeth)
    if rig.encoder.lines <= max_teeth:
        raise RigError(f"{src}: encoder.lines = {rig.encoder.lines} must be > the tooth count "
                       f"of both gears ({max_teeth})")
    g = rig.geometry
    for name, rf, rb in (("pinion", g.rf1, g.rb1), ("gear", g.rf2, g.rb2)):
        if not rf > rb:
            raise RigError(
                f"{src}: {name}.teeth = {getattr(rig, name).teeth}: root circle r_f = "
                f"{rf * 1e3:.4f} mm lies inside the base circle r_b = {rb * 1e3:.4f} mm "
                f"(tooth.dedendum_coeff = {rig.tooth.dedendum_coeff:g}); the stiffness model "
                f"(model.md section 2) supports r_f > r_b only")
    for name, r_int, rf in (("pinion", g.r_int1, g.rf1), ("gear", g.r_int2, g.rf2)):
        if not r_int < rf:
            raise RigError(f"{src}: {name}.bore_radius = {r_int!r} must be < the root radius "
                           f"{rf!r}")
    if not g.s_A > 0.0:
        raise RigError(f"{src}: tooth.addendum_coeff = {rig.tooth.addendum_coeff:g}: gear tip "
                       f"reaches past the pinion base tangency point (s_A = {g.s_A:.3e} m "
                       f"must be > 0, involute interference)")
    if not g.s_E < g.T1T2:
        raise RigError(f"{src}: tooth.addendum_coeff = {rig.tooth.addendum_coeff:g}: pinion "
                       f"tip reaches past the gear base tangency point (involute interference)")
    # Pointed teeth: the half-thickness at the tip must be positive.
    for name, rb, ra, alpha2 in (("pinion", g.rb1, g.ra1, g.alpha2_p),
                                 ("gear", g.rb2, g.ra2, g.alpha2_g)):
        alpha_a = math.acos(rb / ra)
        if not alpha2 - (math.tan(alpha_a) - alpha_a) > 0.0:
            raise RigError(f"{src}: tooth.addendum_coeff = {rig.tooth.addendum_coeff:g}: "
                           f"{name} teeth are pointed (zero tip thickness)")
    if not g.eps_alpha >= 1.0:
        raise RigError(f"{src}: tooth: transverse contact ratio eps_alpha = {g.eps_alpha:.4f} "
                       f"must be >= 1 (from tooth.*, pinion.teeth, gear.teeth)")
    for name, h_fi, theta_f in (("pinion", g.h_fi_p, g.theta_f_p),
                                ("gear", g.h_fi_g, g.theta_f_g)):
        if not (SAINSOT_H_FI[0] <= h_fi <= SAINSOT_H_FI[1]
                and SAINSOT_THETA_F[0] <= theta_f <= SAINSOT_THETA_F[1]):
            warnings.warn(
                f"{src}: {name}.bore_radius: Sainsot fillet formula used outside its validity "
                f"range (h_fi = r_f/r_int = {h_fi:.3f}, needs {SAINSOT_H_FI[0]}..."
                f"{SAINSOT_H_FI[1]}; theta_f = {theta_f:.4f} rad, needs {SAINSOT_THETA_F[0]}..."
                f"{SAINSOT_THETA_F[1]})",
                RigWarning, stacklevel=3)
