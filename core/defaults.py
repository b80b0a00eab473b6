"""Defaults shared by the library, the add-on's properties and the example scenes:
defined here once."""

# Sun lamps per map. Cycles considers every distant light at every shading point, so render
# time grows with the count (bench/render_lamps.py); 64 lamps light a scene within ~2 % of
# the map itself (tests/test_addon_hybrid.py).
LIGHT_COUNT = 64
# Brightest pixels covering this solid angle (steradians, a ~4.5 degree cap) are the
# concentrated part of a map: the sun (envmap.split_concentrated).
CONCENTRATED_SOLID_ANGLE = 0.02
# The visible sun of each map: its concentrated light split into this many lights, which
# merge into one disc per source when within SUN_SOURCE_DEG of each other.
SUN_DISCS = 8
SUN_SOURCE_DEG = 10.0
# Stipples per image and Lloyd iterations of weighted Voronoi stippling.
STIPPLE_COUNT = 4000
LLOYD_ITERATIONS = 30
# Colour clusters per image for colour transfer: the paper's 16,000 (a transportation
# simplex stopped near 3,000 and left visible quantisation).
COLOUR_CLUSTERS = 16000
