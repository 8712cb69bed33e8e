"""Settings validation: every bad value gets a message a designer can act on."""

import pytest

from freecad_micropattern.engine import Settings, SettingsError
from freecad_micropattern.engine.settings import FIELDS, parse_direction


@pytest.mark.parametrize("kwargs, message", [
    (dict(pitch=-0.2), "pitch must be > 0 mm, got -0.2"),
    (dict(pitch=0), "pitch must be > 0 mm, got 0"),
    (dict(pitch="abc"), "pitch must be a number in mm, got 'abc'"),
    (dict(pitch=float("nan")), "pitch must be a finite number"),
    (dict(pitch=1, method="spiral"), "method must be one of slicing-chain, slicing-chain-modified, slicing, direct, got 'spiral'"),
    (dict(pitch=1, direction="w"), "direction must be x, y, z, auto or three numbers ux,uy,uz, got 'w'"),
    (dict(pitch=1, direction="0,0,0"), "direction must not be the zero vector"),
    (dict(pitch=1, direction=(1, 2)), "direction needs three components, got 2"),
    (dict(pitch=1, margin=-1), "margin must be >= 0 mm, got -1"),
    (dict(pitch=1, deflection=0), "deflection must be > 0 mm, got 0"),
    (dict(pitch=1, max_a=200), "max_a must be between 0 and 180 deg, got 200"),
    (dict(pitch=1, normals="bent"), "normals must be one of exact, smooth, facet, got 'bent'"),
    (dict(pitch=1, placement="random"), "placement must be one of centred, thesis, got 'random'"),
    (dict(pitch=1, invert_normals="yes"), "invert_normals must be true or false, got 'yes'"),
    (dict(pitch=1, max_points=0), "max_points must be a positive whole number, got 0"),
])
def test_invalid_settings_are_refused_with_a_specific_message(kwargs, message):
    with pytest.raises(SettingsError) as err:
        Settings(**kwargs)
    assert message in str(err.value)


def test_defaults_and_derived_values():
    s = Settings(pitch=0.35)
    assert s.method == "slicing-chain" and s.direction == "auto" and s.placement == "centred"
    assert s.margin_mm == pytest.approx(0.175)
    assert s.direction_vector() is None
    assert Settings(pitch=1, direction="y").direction_vector() == (0.0, 1.0, 0.0)
    assert Settings(pitch=1, margin=0.0).margin_mm == 0.0
    d = s.as_dict()
    assert set(d) == set(FIELDS) and d["pitch"] == 0.35


def test_settings_are_frozen_and_replace_validates():
    s = Settings(pitch=1.0)
    with pytest.raises(Exception):
        s.pitch = 2.0
    assert s.replace(pitch=2.0).pitch == 2.0
    with pytest.raises(SettingsError):
        s.replace(pitch=-1)


def test_direction_parsing():
    assert parse_direction("X") == (1.0, 0.0, 0.0)
    assert parse_direction("-z") == (0.0, 0.0, -1.0)
    ux, uy, uz = parse_direction("1, 1, 0")
    assert ux == pytest.approx(2 ** -0.5) and uz == 0.0
    assert parse_direction([0, 3, 4]) == pytest.approx((0, 0.6, 0.8))


def test_every_field_documents_its_unit_and_help():
    for name, f in FIELDS.items():
        assert f.metadata["help"], name
        assert "unit" in f.metadata
