"""Settings validation: every bad value gets a message a designer can act on."""

import pytest

from freecad_micropattern.engine import Settings, SettingsError
from freecad_micropattern.engine.settings import FIELDS, parse_direction


@pytest.mark.parametrize("kwargs, message", [
    (dict(pitch=-0.2), "pitch must be > 0 mm, got -0.2"),
    (dict(pitch=0), "pitch must be > 0 mm, got 0"),
    (dict(pitch="abc"), "pitch must be a number in mm, got 'abc'"),
    (dict(pitch=float("nan")), "pitch must be a finite number"),
    (dict(pitch=1, method="spiral"),
     "method must be one of geodesic, slicing-chain, slicing-chain-modified, slicing, direct, "
     "auto, got 'spiral'"),
    (dict(pitch=1, direction="w"),
     "direction must be x, y, z, auto or three numbers ux,uy,uz, got 'w'"),
    (dict(pitch=1, direction="0,0,0"), "direction must not be the zero vector"),
    (dict(pitch=1, direction=(1, 2)), "direction needs three components, got 2"),
    (dict(pitch=1, margin=-1), "margin must be >= 0 mm, got -1"),
    (dict(pitch=1, deflection=0), "deflection must be > 0 mm, got 0"),
    # below ~1e-8 mm OpenCASCADE's mesher aborts the process (issue 14)
    (dict(pitch=1, deflection=1e-9), "deflection must be at least 1e-06 mm"),
    # a mesh coarser than the margin puts its edges inside holes: points off the part
    (dict(pitch=1, deflection=50), "deflection 50 mm is coarser than the 0.5 mm margin the "
                                   "points keep from the faces' edges"),
    (dict(pitch=1, margin=0.2, deflection=0.3), "give at most 0.2 mm"),
    (dict(pitch=1, margin=0, deflection=0.06), "give at most 0.05 mm"),
    (dict(pitch=0.05, margin=0, deflection=0.011), "give at most 0.01 mm (the default is "
                                                   "pitch / 20, at least 0.01 mm)"),
    (dict(dimple_diameter=0.1, density=0.2, deflection=0.1), "coarser than the 0.09908 mm"),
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
    assert s.method == "geodesic" and s.direction == "auto" and s.placement == "centred"
    assert s.layout == "auto" and s.layout_used == "square"
    assert Settings(pitch=1, method="slicing-chain").layout_used == "rows"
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


def test_pitch_from_dimple_diameter_and_density():
    import math

    sq = Settings(dimple_diameter=0.1, density=0.1)
    assert sq.pitch == pytest.approx(0.1 * math.sqrt(math.pi / 0.4))
    hx = Settings(dimple_diameter=0.1, density=0.1, layout="hex")
    assert hx.pitch == pytest.approx(0.1 * math.sqrt(math.pi / (2 * math.sqrt(3) * 0.1)))
    # the area share really is the density: one dimple of area pi D^2/4 per cell
    assert math.pi * 0.01 / 4 / sq.pitch ** 2 == pytest.approx(0.1)
    assert math.pi * 0.01 / 4 / (math.sqrt(3) / 2 * hx.pitch ** 2) == pytest.approx(0.1)
    assert sq.replace(method="slicing-chain", layout="square").pitch == pytest.approx(sq.pitch)


@pytest.mark.parametrize("kwargs, message", [
    (dict(), "give the pitch, or a dimple_diameter together with a density"),
    (dict(dimple_diameter=0.1), "give the pitch, or a dimple_diameter together with a density"),
    (dict(dimple_diameter=-1, density=0.1), "dimple_diameter must be > 0 mm, got -1"),
    (dict(dimple_diameter=0.1, density=1.5), "density must be between 0 and 0.9"),
    (dict(pitch=1.0, dimple_diameter=0.1, density=0.1),
     "give either the pitch or dimple_diameter with density"),
    (dict(pitch=1, layout="spiral"), "layout must be one of auto, rows, square, hex"),
    (dict(pitch=1, seed="edge"), "seed must be one of plane, boundary"),
])
def test_density_and_layout_errors(kwargs, message):
    with pytest.raises(SettingsError) as err:
        Settings(**kwargs)
    assert message in str(err.value)
