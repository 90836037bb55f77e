"""Tests of gear_rig.rig: loading, validation, round trip and fingerprint of rig files."""

import math
from pathlib import Path
import warnings

import pytest
import yaml

from gear_rig.rig import (
    PRESETS,
    Rig,
    RigError,
    RigWarning,
    default_rig_path,
    load_rig,
    rig_from_dict,
)


@pytest.fixture(scope="module")
def rig() -> Rig:
    return load_rig()


@pytest.fixture()
def raw() -> dict:
    """The packaged YAML as a plain dict (fresh copy per test)."""
    with open(default_rig_path(), encoding="utf-8") as fh:
        return yaml.safe_load(fh.read().replace("e9", "e+9").replace("e6", "e+6"))


def _write(tmp_path: Path, d: dict, name: str = "rig.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(d), encoding="utf-8")
    return p


def test_default_rig_is_packaged_table1(rig):
    assert default_rig_path().name == "table1.yaml"
    assert default_rig_path().is_file()
    assert rig.source == str(default_rig_path())
    assert rig.gearbox_name == "rezaei2021_table1"
    assert rig.rig_id == "rezaei2021-table1"


def test_default_rig_values_are_table1_in_si(rig):
    assert rig.tooth.normal_module == 3.0e-3
    assert rig.tooth.normal_pressure_angle == pytest.approx(math.radians(20.0), abs=0)
    assert rig.tooth.helix_angle == pytest.approx(math.radians(15.0), abs=0)
    assert rig.tooth.face_width == 20.0e-3
    # 68.9e9 written without an exponent sign must load as a float (YAML 1.2 syntax).
    assert isinstance(rig.material.youngs_modulus, float)
    assert rig.material.youngs_modulus == 68.9e9
    assert rig.material.shear_modulus == pytest.approx(26.5e9, rel=1e-3)
    assert (rig.pinion.teeth, rig.gear.teeth) == (44, 59)
    assert (rig.pinion.bore_radius, rig.gear.bore_radius) == (25.0e-3, 30.0e-3)
    assert (rig.pinion.mass, rig.gear.mass) == (0.677, 1.259)
    assert (rig.pinion.inertia, rig.gear.inertia) == (1.774e-3, 5.808e-3)
    assert rig.pinion.bearing_radial_stiffness == 23.87e6
    assert rig.gear.bearing_axial_stiffness == 2.079e6
    assert rig.operation.pinion_speed_rpm == 1000.0 and rig.operation.power == 2700.0
    assert rig.model.preset == "paper" and rig.model.te_mode == "mesh"
    assert rig.model.coupling == "normal" and rig.model.limit_line == "parallel"
    assert rig.model.mesh_damping_ratio == 1.0 and rig.model.mesh_error_amplitude == 1.0e-5
    assert rig.model.crack_path_angle == pytest.approx(math.pi / 4)
    assert rig.model.contact_span is None
    assert rig.encoder.lines == 3600 and rig.encoder.clock_hz == 80.0e6
    assert rig.encoder.clock_ppm == 37.0 and rig.encoder.jitter_s == 1.0e-9


def test_default_rig_loads_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_rig()


def test_round_trip_to_dict(rig):
    again = rig_from_dict(rig.to_dict())
    assert again == rig
    assert again.to_dict() == rig.to_dict()
    assert again.fingerprint() == rig.fingerprint()


def test_round_trip_through_yaml_file(rig, tmp_path):
    p = tmp_path / "copy.yaml"
    p.write_text(rig.to_yaml(), encoding="utf-8")
    again = load_rig(p)
    assert again == rig
    assert again.source == str(p)


def test_to_dict_has_the_file_schema(rig, raw):
    d = rig.to_dict()
    assert set(d) == set(raw)
    for section in ("tooth", "material", "pinion", "gear", "operation", "model", "encoder"):
        assert set(d[section]) == set(raw[section]), section
        for key, value in raw[section].items():
            assert d[section][key] == value, f"{section}.{key}"


def test_fingerprint_changes_with_any_value(rig):
    fp = rig.fingerprint()
    assert len(fp) == 64 and int(fp, 16) >= 0
    assert rig.with_values({"operation.pinion_speed_rpm": 900.0}).fingerprint() != fp
    assert rig.with_values({"pinion.mass": 0.678}).fingerprint() != fp
    assert rig.with_values({"model.limit_line": "to_tip"}).fingerprint() != fp
    assert rig.with_values({"gearbox_name": "other"}).fingerprint() != fp
    # Same values -> same fingerprint, whatever the source.
    assert rig_from_dict(rig.to_dict(), source="elsewhere.yaml").fingerprint() == fp


def test_with_values_dotted_names(rig):
    r = rig.with_values({"operation.pinion_speed_rpm": 900})
    assert r.operation.pinion_speed_rpm == 900.0
    assert r.pinion == rig.pinion
    assert rig.operation.pinion_speed_rpm == 1000.0  # the original is untouched
    r2 = rig.with_values({"tooth.helix_angle_deg": 12.0})
    r3 = rig.with_values({"tooth.helix_angle": math.radians(12.0)})
    assert r2.tooth.helix_angle == pytest.approx(math.radians(12.0))
    assert r3 == r2
    assert rig.replace(operation__power=1000.0).operation.power == 1000.0
    r4 = rig.with_values({"model.contact_span_deg": 17.5})
    assert r4.model.contact_span == pytest.approx(math.radians(17.5))


def test_with_values_rejects_unknown_and_invalid(rig):
    with pytest.raises(RigError, match="pinion.weight"):
        rig.with_values({"pinion.weight": 1.0})
    with pytest.raises(RigError, match=r"pinion\.mass = -1 must be > 0"):
        rig.with_values({"pinion.mass": -1})


def test_preset_fills_defaults_explicit_keys_win(raw):
    for key in ("te_mode", "mesh_damping_ratio", "bearing_damping_ratio"):
        del raw["model"][key]
    raw["model"]["preset"] = "physical"
    r = rig_from_dict(raw)
    assert r.model.te_mode == PRESETS["physical"]["te_mode"] == "kinematic"
    assert r.model.mesh_damping_ratio == 0.07 and r.model.bearing_damping_ratio == 0.07
    raw["model"]["mesh_damping_ratio"] = 0.2
    r = rig_from_dict(raw)
    assert r.model.mesh_damping_ratio == 0.2 and r.model.bearing_damping_ratio == 0.07
    del raw["model"]["preset"]
    assert rig_from_dict(raw).model.te_mode == "mesh"  # default preset: paper
    del raw["model"]
    r = rig_from_dict(raw)
    assert r.model.preset == "paper" and r.model.limit_line == "parallel"


def test_preset_change_through_with_values(rig):
    r = rig.with_values({"model.preset": "physical"})
    assert r.model.te_mode == "kinematic" and r.model.mesh_damping_ratio == 0.07
    r = rig.with_values({"model.preset": "physical", "model.te_mode": "mesh"})
    assert r.model.te_mode == "mesh"


def test_negative_mass_names_file_and_field(raw, tmp_path):
    raw["pinion"]["mass"] = -1
    p = _write(tmp_path, raw)
    with pytest.raises(RigError) as exc:
        load_rig(p)
    assert str(exc.value) == f"{p}: pinion.mass = -1 must be > 0"


def test_contact_ratio_below_one_is_rejected(raw, tmp_path):
    # Stub teeth: a short addendum shortens the path of contact below one base pitch.
    raw["tooth"]["addendum_coeff"] = 0.55
    p = _write(tmp_path, raw)
    with pytest.raises(RigError, match=r"rig\.yaml: tooth.*contact ratio eps_alpha = 0\.9"):
        load_rig(p)


def test_more_teeth_than_encoder_lines_is_rejected(raw, tmp_path):
    raw["encoder"]["lines"] = 50  # fewer than the 59 gear teeth
    p = _write(tmp_path, raw)
    with pytest.raises(RigError, match=r"rig\.yaml: encoder\.lines = 50 must be >"):
        load_rig(p)


def test_unknown_key_is_rejected(raw, tmp_path):
    raw["gear"]["colour"] = "blue"
    p = _write(tmp_path, raw)
    with pytest.raises(RigError, match=r"rig\.yaml: gear\.colour: unknown key"):
        load_rig(p)
    del raw["gear"]["colour"]
    raw["lubricant"] = "oil"
    with pytest.raises(RigError, match=r"<dict>: lubricant: unknown key"):
        rig_from_dict(raw)


def test_missing_key_is_rejected(raw):
    del raw["tooth"]["face_width"]
    with pytest.raises(RigError, match=r"tooth\.face_width: missing key"):
        rig_from_dict(raw, source="x.yaml")


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("pinion", "teeth", 44.0, r"pinion\.teeth = 44\.0 must be an integer"),
        ("pinion", "teeth", 4, r"pinion\.teeth = 4 must be >= 5"),
        ("tooth", "normal_module", "3mm", r"tooth\.normal_module = '3mm' must be a number"),
        ("tooth", "face_width", 0.0, r"tooth\.face_width = 0\.0 must be > 0"),
        ("material", "poisson_ratio", 0.5, r"material\.poisson_ratio = 0\.5 must be in"),
        ("material", "youngs_modulus", True, r"youngs_modulus = True must be a number"),
        ("tooth", "helix_angle_deg", 50, r"tooth\.helix_angle_deg = 50 must be in"),
        ("tooth", "normal_pressure_angle_deg", 0, r"normal_pressure_angle_deg = 0 must be in"),
        ("model", "mesh_damping_ratio", -0.1, r"model\.mesh_damping_ratio = -0\.1 must be >= 0"),
        ("model", "te_mode", "velocity", r"model\.te_mode = 'velocity' must be one of"),
        ("model", "coupling", "weird", r"model\.coupling = 'weird' must be one of"),
        ("model", "limit_line", "curved", r"model\.limit_line = 'curved' must be one of"),
        ("model", "crack_path_angle_deg", 90, r"crack_path_angle_deg = 90 must be in"),
        ("gear", "bearing_axial_stiffness", -5.0, r"gear\.bearing_axial_stiffness = -5\.0"),
        ("operation", "pinion_speed_rpm", float("nan"), r"pinion_speed_rpm = nan must be"),
        ("encoder", "jitter_s", -1e-9, r"encoder\.jitter_s = -1e-09 must be >= 0"),
        ("encoder", "index_offset_deg", 360, r"index_offset_deg = 360 must be in \[0, 360\)"),
        ("encoder", "index_offset_deg", -0.5, r"index_offset_deg = -0\.5 must be in \[0, 360\)"),
        ("gear", "bore_radius", 0.09, r"gear\.bore_radius = 0\.09 must be < the root radius"),
    ],
)
def test_field_validation(raw, section, key, value, message):
    raw[section][key] = value
    with pytest.raises(RigError, match=message) as exc:
        rig_from_dict(raw, source="bad.yaml")
    assert str(exc.value).startswith("bad.yaml: ")
    assert isinstance(exc.value, ValueError)


def test_root_inside_base_circle_is_rejected(raw):
    raw["pinion"]["teeth"] = 20
    raw["pinion"]["bore_radius"] = 10e-3
    with pytest.raises(RigError, match=r"pinion\.teeth = 20: root circle"):
        rig_from_dict(raw)


def test_sainsot_range_warns_not_fails(raw):
    raw["pinion"]["bore_radius"] = 60e-3  # h_fi = 64.58/60 = 1.08 < 1.4
    with pytest.warns(RigWarning, match=r"pinion\.bore_radius: Sainsot.*h_fi = r_f/r_int = 1\.076"):
        r = rig_from_dict(raw)
    assert r.pinion.bore_radius == 60e-3


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(RigError, match="cannot read"):
        load_rig(tmp_path / "nope.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("tooth: [1, 2\n", encoding="utf-8")
    with pytest.raises(RigError, match="broken.yaml: malformed YAML"):
        load_rig(p)
    p.write_text("- 1\n- 2\n", encoding="utf-8")
    with pytest.raises(RigError, match="must be a mapping"):
        load_rig(p)


def test_rig_is_frozen_and_hashable(rig):
    with pytest.raises(AttributeError):
        rig.pinion.mass = 1.0  # type: ignore[misc]
    assert hash(rig) == hash(rig_from_dict(rig.to_dict()))


def test_malformed_yaml_is_one_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("gear:\n  teeth: [1\n")
    with pytest.raises(RigError) as err:
        load_rig(p)
    assert "malformed YAML" in str(err.value) and "\n" not in str(err.value)


def test_huge_rig_value_is_cut():
    from gear_rig.schema import require_number

    with pytest.raises(RigError) as err:
        require_number("q" * 1_000_000, "operation.power")
    assert len(str(err.value)) < 200 and "1000000 characters" in str(err.value)


def test_index_offset_defaults_to_zero_and_keeps_old_fingerprints(rig, raw):
    """No ``encoder.index_offset_deg``: 0, and the rig (so its curve cache key) unchanged."""
    assert rig.encoder.index_offset == 0.0
    assert rig.geometry.theta_off == 0.0
    assert "index_offset_deg" not in rig.to_dict()["encoder"]
    raw["encoder"]["index_offset_deg"] = 0.0
    assert rig_from_dict(raw).fingerprint() == rig.fingerprint()


def test_index_offset_moves_tooth_one(rig, raw, tmp_path):
    """``index_offset_deg``: degrees in the file, rad inside, the geometry's theta_off.

    So the simulation's mesh and the monitor's contact zones both start there.
    """
    from gear_rig.geometry import contact_zones

    raw["encoder"]["index_offset_deg"] = 3.7
    shifted = load_rig(_write(tmp_path, raw))
    assert shifted.encoder.index_offset == pytest.approx(math.radians(3.7), abs=1e-15)
    assert shifted.geometry.theta_off == shifted.encoder.index_offset
    assert shifted.fingerprint() != rig.fingerprint()
    assert rig_from_dict(shifted.to_dict()) == shifted
    delta = contact_zones(shifted.geometry) - contact_zones(rig.geometry)
    assert delta == pytest.approx(math.radians(3.7), abs=1e-12)
    via = rig.with_values({"encoder.index_offset_deg": 3.7})
    assert via.encoder.index_offset == shifted.encoder.index_offset
