"""Transport between the bulk KAM islands (paper §5): the last side change of every tracer that
goes from one island's neighbourhood to the other's goes through the cap where the bulk
heteroclinic barrier is intact (theta_z = theta_x = pi), and straight across the bowl where it
is not (theta_x = 0.95 pi, no heteroclinic connection).  The side changes of the arriving
tracers start near the layer manifolds (the tangle) more often than the measure lies there at
theta = pi, less often at 0.95 pi.  Plain counts over ts.iterate; no kernel of the module."""

import math

import pytest

from tumblerstudy.dynamics.island_paths import island_paths

KW = dict(periods=1000, spacing=0.01, near=0.05)


def test_through_the_layer_where_the_barrier_holds():
    r = island_paths(0.15, math.pi, math.pi, 0.62, **KW)
    assert r.barrier == "heteroclinic curve"
    assert r.arrived > 0.01
    assert r.last_via_cap == r.arrived                   # every arrival: last change via the cap
    assert r.switch_from_cap > 0.5
    assert r.switch_near_tangle > 1.5 * r.measure_near_tangle


def test_straight_across_where_it_does_not():
    r = island_paths(0.15, math.pi, 0.95 * math.pi, 0.62, **KW)
    assert r.barrier == "plane x = z"
    assert r.arrived > 0.01
    assert r.last_via_cap < 0.5 * r.arrived
    assert r.switch_near_tangle < r.measure_near_tangle


def test_bad_input():
    with pytest.raises(ValueError, match="spacing"):
        island_paths(0.15, math.pi, math.pi, 0.62, spacing=0.5)
