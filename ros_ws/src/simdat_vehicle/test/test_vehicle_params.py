import math

import pytest

from simdat_vehicle.vehicle_params import DEFAULT_VEHICLE_PATH, load_vehicle_params


def test_default_vehicle_loads_with_si_units():
    params = load_vehicle_params()
    assert params.engine.idle_speed_radps == pytest.approx(750.0 * math.pi / 30.0)
    assert params.transmission.gear_count == 7
    assert params.transmission.overall_ratio(1) == pytest.approx(3.765 * 4.8)
    assert max(params.engine.full_load_torque_nm) == 200.0


def _write_variant(tmp_path, old, new):
    text = DEFAULT_VEHICLE_PATH.read_text(encoding='utf-8')
    assert old in text
    path = tmp_path / 'car.yaml'
    path.write_text(text.replace(old, new, 1), encoding='utf-8')
    return path


@pytest.mark.parametrize(('old', 'new', 'key'), [
    ('mass_kg: 1345.0', 'mass_kg: -5', 'body.mass_kg'),
    ('drag_coefficient: 0.27', 'drag_coefficient: 2.7', 'body.drag_coefficient'),
    ('idle_speed_rpm: 750.0', 'idle_speed_rpm: fast', 'engine.idle_speed_rpm'),
    ('efficiency: 0.95', 'efficiency: 0.95\n  gears: 7', 'transmission.gears'),
    ('final_drive_ratios: [4.800, 4.800,', 'final_drive_ratios: [4.800,',
     'transmission.final_drive_ratios'),
])
def test_bad_value_names_file_and_key(tmp_path, old, new, key):
    path = _write_variant(tmp_path, old, new)
    with pytest.raises(ValueError) as info:
        load_vehicle_params(path)
    assert str(path) in str(info.value)
    assert key in str(info.value)
