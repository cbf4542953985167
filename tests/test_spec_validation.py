"""Arm spec loading: validation errors name the field; units convert; checked-in URDFs are fresh."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from arm.errors import InvalidInput
from arm.model import URDF_DIR, load_arm, shipped_arms
from arm.spec import load_spec, spec_from_dict
from arm.urdf import urdf_from_spec


@pytest.fixture()
def ur5e_dict() -> dict:
    return yaml.safe_load((URDF_DIR / "ur5e.yaml").read_text())


def test_shipped_arms_are_listed():
    assert {"ur5e", "ur5", "aubo_i5"} <= set(shipped_arms())


@pytest.mark.parametrize("name", ["ur5e", "ur5", "aubo_i5"])
def test_checked_in_urdf_is_what_the_generator_writes_now(name):
    """Fails when a spec or the generator changed without `harvest-arm urdf NAME -o ...`."""
    expected = urdf_from_spec(load_spec(URDF_DIR / f"{name}.yaml"))
    assert (URDF_DIR / f"{name}.urdf").read_text() == expected, (
        f"urdf/{name}.urdf is stale: run harvest-arm urdf {name} -o urdf/{name}.urdf"
    )


def test_wrong_joint_count(ur5e_dict):
    ur5e_dict["joints"] = ur5e_dict["joints"][:5]
    with pytest.raises(InvalidInput, match=r"joints: got 5, expected a list of 6 joints"):
        spec_from_dict(ur5e_dict)


def test_nan_length(ur5e_dict):
    ur5e_dict["joints"][2]["a"] = math.nan
    with pytest.raises(InvalidInput, match=r"joints\[2\]\.a: .*finite"):
        spec_from_dict(ur5e_dict)


def test_nan_from_yaml_text(ur5e_dict):
    text = yaml.safe_dump(ur5e_dict).replace("d: 0.1333", "d: .nan", 1)
    with pytest.raises(InvalidInput, match=r"joints\[3\]\.d"):
        spec_from_dict(yaml.safe_load(text))


def test_lower_above_upper(ur5e_dict):
    ur5e_dict["joints"][4]["limits"] = [10, -10]
    with pytest.raises(InvalidInput, match=r"joints\[4\]\.limits: .*lo <= hi"):
        spec_from_dict(ur5e_dict)


def test_unknown_convention(ur5e_dict):
    ur5e_dict["convention"] = "craig"
    with pytest.raises(InvalidInput, match=r"convention: got 'craig', expected one of standard"):
        spec_from_dict(ur5e_dict)


@pytest.mark.parametrize("key, unit", [("length", "inch"), ("angle", "grad")])
def test_unknown_unit(ur5e_dict, key, unit):
    ur5e_dict["units"][key] = unit
    with pytest.raises(InvalidInput, match=rf"units\.{key}: got '{unit}'"):
        spec_from_dict(ur5e_dict)


def test_missing_field_and_bad_velocity(ur5e_dict):
    broken = copy.deepcopy(ur5e_dict)
    del broken["joints"][1]["alpha"]
    with pytest.raises(InvalidInput, match=r"joints\[1\]\.alpha"):
        spec_from_dict(broken)
    ur5e_dict["joints"][0]["max_velocity"] = -1
    with pytest.raises(InvalidInput, match=r"joints\[0\]\.max_velocity: .*positive"):
        spec_from_dict(ur5e_dict)


def test_file_errors_name_the_path(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(InvalidInput, match="bad.yaml"):
        load_spec(bad)
    with pytest.raises(InvalidInput, match="missing.yaml"):
        load_spec(tmp_path / "missing.yaml")


def test_millimetres_and_degrees_equal_metres_and_radians(ur5e_dict):
    assert ur5e_dict["units"] == {"length": "m", "angle": "deg"}
    mm = copy.deepcopy(ur5e_dict)
    mm["units"]["length"] = "mm"
    for row in mm["joints"]:
        row["d"] *= 1000
        row["a"] *= 1000
    rad = copy.deepcopy(ur5e_dict)
    rad["units"]["angle"] = "rad"
    for row in rad["joints"]:
        for key in ("alpha", "theta_offset"):
            row[key] = math.radians(row.get(key, 0))
        row["limits"] = [math.radians(v) for v in row["limits"]]
        for key in ("max_velocity", "max_acceleration", "max_jerk"):
            row[key] = math.radians(row[key])
    q = np.array([0.3, -1.1, 0.9, -0.4, 1.3, 0.2])
    X = load_arm("ur5e").fk(q)
    for variant in (mm, rad):
        spec = spec_from_dict(variant)
        assert np.allclose(load_arm(spec).fk(q), X, atol=1e-12)
        assert np.allclose(spec.limits.velocity, np.radians(180))


def test_unit_of_the_wrong_type_is_invalid_input_not_a_crash(ur5e_dict):
    ur5e_dict["units"]["length"] = ["m"]
    with pytest.raises(InvalidInput, match=r"units\.length"):
        spec_from_dict(ur5e_dict)


def _as(ur5e_dict, change):
    spec = copy.deepcopy(ur5e_dict)
    change(spec)
    return spec


def test_keys_the_spec_would_ignore_are_refused(ur5e_dict):
    # before: a joint's "offset" (meant as theta_offset) and a top-level "joint" were ignored
    spec = _as(ur5e_dict, lambda d: d["joints"][2].update(offset=90))
    with pytest.raises(InvalidInput) as caught:
        spec_from_dict(spec)
    assert str(caught.value) == (
        "joints[2].offset: got 'offset', expected one of d, a, alpha, theta_offset, limits, "
        "max_velocity, max_acceleration, max_jerk, mass"
    )
    spec = _as(ur5e_dict, lambda d: d.update(joint=[]))
    with pytest.raises(InvalidInput, match=r"^joint: got 'joint', expected one of name, conv"):
        spec_from_dict(spec)


def test_degrees_declared_as_radians_are_refused(ur5e_dict):
    # before: alpha 90 and limits +-360 were read as radians: a different, wrong arm
    spec = _as(ur5e_dict, lambda d: d.update(units={"length": "m", "angle": "rad"}))
    with pytest.raises(InvalidInput) as caught:
        spec_from_dict(spec)
    assert str(caught.value) == (
        "joints[0].alpha: got 90, expected an angle [rad] within 2 pi "
        "(degrees? set units: {angle: deg})"
    )
    for row in spec["joints"]:  # the alphas in radians, the limits still in degrees
        row["alpha"] = math.radians(row["alpha"])
    with pytest.raises(InvalidInput, match=r"^joints\[0\]\.limits: got \[-360, 360\], expected"):
        spec_from_dict(spec)


@pytest.mark.parametrize(
    ("unit", "scale", "summed", "other"), [("mm", 1.0, 1.312, "m"), ("m", 1000.0, 1312.0, "mm")]
)
def test_lengths_in_the_other_unit_are_refused(ur5e_dict, unit, scale, summed, other):
    def change(d):
        d["units"] = {"length": unit, "angle": "deg"}
        for row in d["joints"]:
            row["a"], row["d"] = row["a"] * scale, row["d"] * scale

    with pytest.raises(InvalidInput) as caught:
        spec_from_dict(_as(ur5e_dict, change))
    size = summed / 1000.0 if unit == "mm" else summed
    assert str(caught.value) == (
        f"joints[*].a, d: got '{size:.4g} m summed', expected an arm 0.05 to 20 m long "
        f"(lengths in {other}? set units: {{length: {other}}})"
    )
    # the same numbers under the right unit: the UR5e (0.425 + 0.3922 + d's = 1.312 m)
    right = _as(ur5e_dict, change)
    right["units"]["length"] = other
    assert sum(abs(j.a) + abs(j.d) for j in spec_from_dict(right).joints) == pytest.approx(1.3123)


def test_an_empty_or_comment_only_spec_says_so(tmp_path):
    path = tmp_path / "arm.yaml"
    path.write_text("# my arm\n# TODO\n")
    with pytest.raises(InvalidInput) as caught:
        load_spec(path)
    assert str(caught.value) == (
        f"{path}: got 'an empty file (or only comments)', expected a YAML arm spec"
    )
