"""The rig YAML schema: presets, field specifications and validation.

The YAML file is a human edge (contract.md, "Rig description"): angles are given in
degrees in keys ending in ``_deg``, everything else in SI units. :func:`validate_rig_mapping`
checks a loaded mapping and returns its sections as attribute-name -> SI value dicts
(radians, the ``_deg`` suffix dropped), from which :func:`gear_rig.rig.rig_from_dict`
builds the frozen dataclasses.

Validation (``RigError``, a ``ValueError``, naming the file and the dotted field):
unknown and missing keys, types, ranges, and, on the built rig
(:func:`check_consistency`), a transverse contact ratio of at least 1, no involute
interference, root circle outside the base circle (the stiffness model of model.md
section 2 extends the involute down to the root circle). Parameters outside the validity
range of Sainsot's fillet formula only warn (:class:`RigWarning`).

No rclpy import.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import math
from pathlib import Path
import re
from typing import TYPE_CHECKING, Any
import warnings

import yaml

from gear_rig.text import echo, one_line

if TYPE_CHECKING:
    from gear_rig.rig import Rig

__all__ = [
    "COUPLINGS",
    "LIMIT_LINES",
    "PRESETS",
    "SAINSOT_H_FI",
    "SAINSOT_THETA_F",
    "TE_MODES",
    "RigError",
    "RigWarning",
    "check_consistency",
    "read_rig_yaml",
    "require_number",
    "validate_rig_mapping",
]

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
    """A rig description is invalid. The message names the file and the dotted field.

    The message is one line of a readable length (:func:`gear_rig.text.one_line`).
    """

    def __init__(self, message: object = "") -> None:
        """Keep ``message`` as one bounded line."""
        super().__init__(one_line(message))


class RigWarning(UserWarning):
    """A rig is valid but outside a model's validity range (e.g. Sainsot's fillet formula)."""


# --------------------------------------------------------------------------------------
# Reading YAML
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


def read_rig_yaml(path: Path) -> Any:
    """The YAML document of a rig file (YAML 1.2 floats such as ``68.9e9`` included).

    Raises:
        RigError: unreadable file or malformed YAML, naming the file.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RigError(f"{path}: cannot read rig file ({exc.strerror or exc})") from exc
    try:
        return yaml.load(text, Loader=_RigLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise RigError(f"{path}: malformed YAML ({one_line(exc)})") from None


# --------------------------------------------------------------------------------------
# Field specifications and section validation
# --------------------------------------------------------------------------------------

# Field specifications: name -> (kind, check). Kinds: "float", "int", "str", "choice",
# "angle" (YAML degrees -> rad), "opt_angle" (None allowed).
_Check = tuple[str, Any]


def _pos(v: float) -> str | None:
    return None if v > 0 else "must be > 0"


def _nonneg(v: float) -> str | None:
    return None if v >= 0 else "must be >= 0"


def _range(lo: float, hi: float, lo_incl: bool = False,
           hi_incl: bool = False) -> Callable[[float], str | None]:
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
    # Pinion encoder index mark to the reference of tooth 1 (model.md section 1).
    "index_offset_deg": ("angle", _range(0.0, 360.0, lo_incl=True)),
}
_ENCODER_DEFAULTS: dict[str, Any] = {"graduation_error": 0.0, "index_offset_deg": 0.0}
_SECTIONS = ("tooth", "material", "pinion", "gear", "operation", "model", "encoder")
_TOP = ("gearbox_name", "rig_id", *_SECTIONS, "calibration")
"""Top-level keys; ``calibration`` is optional (gear_rig.calibration validates it)."""


def require_number(value: Any, where: str) -> float:
    """``value`` as a float; RigError naming ``where`` unless it is an int or float (not bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RigError(f"{where} = {echo(value)} must be a number")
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
                raise RigError(f"{where} = {echo(value)} must be one of {', '.join(check)}")
            out[attr] = value
            continue
        if kind == "str":
            if not isinstance(value, str) or not value.strip():
                raise RigError(f"{where} = {echo(value)} must be a non-empty string")
            out[attr] = value
            continue
        if kind == "opt_angle" and value is None:
            out[attr] = None
            continue
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise RigError(f"{where} = {echo(value)} must be an integer")
            num: float = value
        else:
            num = require_number(value, where)
            if not math.isfinite(num):
                raise RigError(f"{where} = {echo(value)} must be finite")
        problem = check(num)
        if problem:
            raise RigError(f"{where} = {echo(value)} {problem}")
        out[attr] = math.radians(num) if kind in ("angle", "opt_angle") else num
    return out


def validate_rig_mapping(d: Any, src: str) -> dict[str, Any]:
    """Check a rig mapping in the YAML schema; return its values in SI units.

    Args:
        d: Mapping as loaded from the YAML file (degrees in ``_deg`` keys).
        src: Name used in error messages (the file, or ``'<dict>'``).

    Returns:
        ``gearbox_name`` and ``rig_id`` (str) and one dict per section (``tooth``,
        ``material``, ``pinion``, ``gear``, ``operation``, ``model``, ``encoder``) of
        attribute name -> value, angles in rad, the model and encoder defaults filled in.

    Raises:
        RigError: the first problem found, as ``"<source>: <section>.<key> = <value> <why>"``.
    """
    if not isinstance(d, Mapping):
        raise RigError(f"{src}: a rig description must be a mapping, got {type(d).__name__}")
    unknown = [k for k in d if k not in _TOP]
    if unknown:
        raise RigError(f"{src}: {unknown[0]}: unknown key (allowed: {', '.join(_TOP)})")
    for key in ("gearbox_name", "rig_id"):
        if key not in d:
            raise RigError(f"{src}: {key}: missing key")
        if not isinstance(d[key], str) or not d[key].strip():
            raise RigError(f"{src}: {key} = {echo(d[key])} must be a non-empty string")
    for key in _SECTIONS:
        if key not in d and key != "model":
            raise RigError(f"{src}: {key}: missing section")

    out: dict[str, Any] = {"gearbox_name": d["gearbox_name"], "rig_id": d["rig_id"]}
    out["tooth"] = _parse_section(d["tooth"], _TOOTH, "tooth", src)
    out["material"] = _parse_section(d["material"], _MATERIAL, "material", src)
    out["pinion"] = _parse_section(d["pinion"], _BODY, "pinion", src)
    out["gear"] = _parse_section(d["gear"], _BODY, "gear", src)
    out["operation"] = _parse_section(d["operation"], _OPERATION, "operation", src)

    raw_model = d.get("model") or {}
    preset = raw_model.get("preset", "paper") if isinstance(raw_model, Mapping) else "paper"
    model_defaults = dict(_MODEL_DEFAULTS, preset="paper")
    if isinstance(preset, str) and preset in PRESETS:
        model_defaults.update(PRESETS[preset])
    out["model"] = _parse_section(raw_model, _MODEL, "model", src, model_defaults)
    out["encoder"] = _parse_section(d["encoder"], _ENCODER, "encoder", src, _ENCODER_DEFAULTS)
    return out


def check_consistency(rig: Rig) -> None:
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
