"""Defaults shared by the library, the add-on's properties and the example scenes:
defined here once."""

# Sun lamps per map. Cycles considers every distant light at every shading point, so render
# time grows with the count (bench/render_lamps.py); 64 lamps light a scene within ~2 % of
# the map itself (tests/test_addon_hybrid.py).
LIGHT_COUNT = 64
# Brightest pixels covering this solid angle (steradians, a ~4.5 degree cap) are the
# concentrated part of a map: the sun (envmap.split_concentrated).
CONCENTRATED_SOLID_ANGLE = 0.02
# Discs the visible sun of each map is made of (its concentrated light, split like lamps).
SUN_DISCS = 4
# Stipples per image and Lloyd iterations of weighted Voronoi stippling.
STIPPLE_COUNT = 4000
LLOYD_ITERATIONS = 30
