import numpy as np
import pytest

from invpend.hardware import Quantizer, dead_zone, dead_zone_inverse, friction_force, saturate


def test_quantizer_12_bit():
    q = Quantizer(-10.0, 10.0, 12)
    assert q.levels == 4096 and q.lsb == 20 / 4096
    assert q.code(-10.0) == 0 and q.code(10.0) == 4095 and q.code(99.0) == 4095
    assert q.code(0.0) == 2048 and q(0.0) == 0.0 and q.value(4095) == 10.0 - 20 / 4096
    x = np.linspace(-10, 10 - q.lsb, 1001)
    assert np.max(np.abs(q(x) - x)) <= q.lsb / 2 + 1e-12
    np.testing.assert_array_equal(q.code(q.value(np.arange(4096))), np.arange(4096))


def test_quantizer_on_a_float_is_the_array_rule():
    q = Quantizer(-10.0, 10.0, 12)
    # inside the range, on a code, half an LSB either side, and beyond each end (clipped to the end codes)
    values = [0.0, 1.234, -10.0, -10.0 + q.lsb / 2, 10.0 - q.lsb, 10.0, 10.0 - q.lsb / 2 - 1e-12, -99.0, 99.0]
    for v in values:
        got = q(v)
        assert isinstance(got, float) and got == float(q(np.array([v]))[0])
    assert q(-99.0) == -10.0 and q(99.0) == 10.0 - q.lsb and q(10.0 - q.lsb / 2 - 1e-12) == 10.0 - q.lsb


def test_quantizer_bad_range():
    with pytest.raises(ValueError, match="hi > lo"):
        Quantizer(1.0, 1.0)
    with pytest.raises(ValueError, match="bits"):
        Quantizer(0.0, 1.0, 0)


def test_dead_zone_and_inverse():
    v = np.array([-2.0, -0.5, 0.0, 0.3, 1.5])
    np.testing.assert_allclose(dead_zone(v, 0.5), [-1.5, 0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(dead_zone(dead_zone_inverse(v, 0.5), 0.5), v)
    with pytest.raises(ValueError, match="width"):
        dead_zone(v, -1)


def test_saturate_and_friction():
    np.testing.assert_allclose(saturate([-20, 3, 20], 10), [-10, 3, 10])
    f = friction_force(np.array([-1.0, 0.0, 1.0]), coulomb=2.0, viscous=3.0)
    np.testing.assert_allclose(f, [-5.0, 0.0, 5.0], rtol=1e-6)
    with pytest.raises(ValueError, match="non-negative"):
        friction_force(1.0, coulomb=-1)
