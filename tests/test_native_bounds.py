"""The pricing bounds of the native solver, checked directly: native/tests/bound_check.cpp
builds k-d trees over random targets with smooth, rough and partly huge heights (2-D and
3-D, at the origin and shifted by 1e4) and compares every node's bounds with the least
cost + height over its points for every query point, after the planes are fitted and after
they are shifted where the heights rose together (or, for a large node, nearly together); and
the bound between two boxes, with which a pass settles a group of sources at once, against
the point bounds and (sphere, torus) every pair's cost. A bound above a key would let a
pricing pass miss a violating arc, so the certificate would not be one."""
import re

from helpers import run_native_check


def test_node_bounds_never_exceed_a_key_and_planes_are_tighter_on_smooth_heights(tmp_path):
    code, out, rows = run_native_check(
        "bound_check", tmp_path, r"field (\d+) dim (\d+) offset (\S+) checked (\d+) violations (\d+) tighter (\d+) shifted (\d+) loosened (\d+) grouped (\d+)")
    assert code == 0 and len(rows) == 12, out
    for field, dim, offset, checked, violations, tighter, shifted, loosened, grouped in rows:
        assert violations == 0 and grouped > 100000
        # the shifted planes, and those loosened, were among those checked
        assert shifted > 0 and loosened > 0, (field, dim, offset)
        if field == 0:  # smooth heights: the plane is the tighter bound on most nodes
            assert tighter >= 0.5 * checked, (field, dim, offset, tighter, checked)


def test_box_to_box_bounds_stay_below_every_pair_on_the_sphere_and_the_torus(tmp_path):
    code, out, rows = run_native_check("bound_check", tmp_path, r"group \w+ checked (\d+) violations (\d+)")
    names = re.findall(r"group (\w+) checked", out)
    assert code == 0 and sorted(names) == sorted(["sphere", "torus", "euclidean"] * 2), out
    for checked, violations in rows:
        assert checked > 100000 and violations == 0
