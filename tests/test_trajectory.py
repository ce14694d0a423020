"""tumblerstudy.trajectory: continuous exact path, checked against iterate/rotate and in_layer."""

import math

import numpy as np
import pytest

import tumblerstudy as ts

P_FIG = ts.Protocol(0.15, 0.165, 5 * math.pi / 12, 5 * math.pi / 12)
X0 = np.array([-0.25, -0.5, -0.1])


@pytest.mark.parametrize("protocol", [P_FIG, ts.Protocol(0.15, 0.15, math.pi, math.pi),
                                      ts.Protocol(0.2, 0.1, 12 * math.pi / 11, math.pi)])
def test_rotation_ends_equal_the_map(protocol):
    n = 37
    ds = ts.trajectory(X0, protocol, 4, n)
    pos = ds.position.values
    assert pos.shape == (2 * 4 * n + 1, 3)
    np.testing.assert_array_equal(pos[0], X0)
    ends = pos[ds.rotation_end.values]
    # ends alternate: after z rotation, after x rotation, ...
    want = []
    x = X0.copy()
    for _ in range(4):
        x = ts.rotate(x, protocol.eps_z, protocol.theta_z, "z")
        want.append(x)
        x = ts.rotate(x, protocol.eps_x, protocol.theta_x, "x")
        want.append(x)
    np.testing.assert_array_equal(ends, np.array(want))
    # the period map's kernels: the same map (4 periods keep round-off from being amplified)
    np.testing.assert_allclose(ends[1::2], ts.orbit(X0, protocol, 4)[1:], rtol=0, atol=1e-13)
    np.testing.assert_allclose(pos[-1], ts.iterate(X0, protocol, 4), rtol=0, atol=1e-13)


def test_region_and_axis_match_the_region_test():
    ds = ts.trajectory(X0, P_FIG, 3, 200)
    pos = ds.position.values
    axis = ds.axis.values
    lay = ds.in_layer.values
    for ax, eps in (("z", P_FIG.eps_z), ("x", P_FIG.eps_x)):
        sel = axis == ax
        want = ts.in_layer(pos[sel], eps, ax)
        # away from the interface the two region tests must agree exactly
        delta = ts.model.layer_depth(pos[sel], eps)
        away = np.abs(pos[sel, 1] + delta) > 1e-9
        assert away.sum() > 0.9 * sel.sum()
        np.testing.assert_array_equal(lay[sel][away], want[away])
    # the figure's tracer visits the layer in both rotations
    assert lay[axis == "z"].any() and lay[axis == "x"].any()
    assert set(ds.region.values) == {"bulk", "layer"}


def test_path_is_continuous_and_moves_along_streamlines():
    ds = ts.trajectory(X0, P_FIG, 2, 400)
    pos = ds.position.values
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    # speed is at most 1/eps in the layer: one step of 5pi/12/400 moves at most that far
    assert step.max() < (5 * math.pi / 12 / 400) * math.sqrt(1 / 0.15 ** 2 + 1) * 1.01
    # z fixed during z rotations, x fixed during x rotations
    k = np.arange(pos.shape[0] - 1)
    rot = k // 400
    for r in range(4):
        seg = pos[:-1][rot == r]
        c = 2 if r % 2 == 0 else 0
        assert np.ptp(seg[:, c]) == 0.0
    # bulk radius is constant within bulk stretches of each rotation
    lay = ds.in_layer.values[:400]
    first_bulk = ds.radius.values[:400][: np.argmax(lay)]
    assert first_bulk.size > 10 and np.ptp(first_bulk) < 1e-12


def test_angle_and_metadata():
    ds = ts.trajectory(X0, P_FIG, 2, 10)
    a = ds.angle.values
    assert a[0] == 0.0
    assert a[-1] == pytest.approx(2 * (P_FIG.theta_z + P_FIG.theta_x))
    assert np.all(np.diff(a) > 0)
    assert list(ds.coord.values) == ["x", "y", "z"]
    assert ds.angle.attrs["units"] == "radian"


def test_bad_input():
    with pytest.raises(ValueError):
        ts.trajectory(X0, P_FIG, 0, 10)
    with pytest.raises(ValueError):
        ts.trajectory(X0, P_FIG, 1, 0)
    with pytest.raises(ValueError):
        ts.trajectory([[0, -0.5, 0], [0, -0.4, 0]], P_FIG, 1, 10)
    with pytest.raises(ts.DomainError):
        ts.trajectory([0, 0.5, 0], P_FIG, 1, 10)
