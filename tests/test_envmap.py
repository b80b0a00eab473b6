"""Environment maps -> lights: mapping convention, energy, irradiance, motion, sequences."""
import os

import numpy as np
import pytest

from helpers import bundled_world_maps
from displacement_interpolation.core import envmap as em
from displacement_interpolation.core.manifold import Sphere


def sun_map(direction, h=128, strength=5000.0, sky=0.2, radius_deg=2.0):
    """A synthetic sky: dim uniform sky plus a sun disc around `direction` (Blender frame)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    dirs = em.pixel_directions(h, 2 * h)
    img = np.full((h, 2 * h, 3), sky)
    img[(dirs @ d) > np.cos(np.radians(radius_deg))] = strength
    return img


def dominant(lights):
    return em.dominant_direction(lights, within_deg=10.0)


def from_az_el(az, el):
    az, el = np.radians(az), np.radians(el)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def test_uv_convention_matches_blender():
    # Blender's equirectangular mapping: u = 0.5 - atan2(y, x) / 2pi, v = 0.5 + asin(z) / pi.
    d = em.pixel_directions(64, 128)
    u, v = em.direction_to_uv(d)
    rows, cols = np.mgrid[0:64, 0:128]
    assert np.allclose(u, (cols + 0.5) / 128)
    assert np.allclose(v, 1 - (rows + 0.5) / 64)
    assert np.isclose(em.pixel_solid_angles(64, 128).sum() * 128, 4 * np.pi)


def test_brightest_light_points_at_the_sun():
    for az, el in [(30, 40), (-120, 10), (200, 65)]:
        sun = from_az_el(az, el)
        lights = em.extract_lights(sun_map(sun), 64)
        # Measured 0.08, 0.27, 0.12 degrees (the disc is 2 degrees across, 128 x 256 map).
        assert np.degrees(np.arccos(np.clip(dominant(lights) @ sun, -1, 1))) < 0.8


# Relative RMS irradiance error of the lights against the map. Measured (luminance, 300
# lights / per channel, 100 per channel): sunrise 0.044 / 0.21 %, sunset 0.11 / 0.65 %,
# city 0.10 / 0.39 %, forest 0.11 / 0.68 %.
IRRADIANCE_BOUND = {"luminance": 0.0035, "per_channel": 0.02}


@pytest.mark.parametrize("name", ["sunrise", "sunset", "city", "forest"])
@pytest.mark.parametrize("mode", ["luminance", "per_channel"])
def test_lights_carry_all_energy_and_irradiance(name, mode):
    img = em.load(os.path.join(bundled_world_maps(), name + ".exr"))
    assert img.shape == (512, 1024, 3)
    lights = em.extract_lights(img, 300 if mode == "luminance" else 100, mode)
    total = em.map_energy(em.validate(img)[0])
    assert np.allclose(lights.total_power(), total, rtol=1e-12)  # measured <= 1e-13
    assert em.irradiance_error(img, lights) <= IRRADIANCE_BOUND[mode]


def test_sun_moves_on_the_geodesic_not_a_crossfade():
    s0, s1 = from_az_el(0, 30), from_az_el(60, 30)
    a = em.extract_lights(sun_map(s0), 64)
    b = em.extract_lights(sun_map(s1), 64)
    paths = em.interpolate_lights(a, b)
    mid = paths.at(0.5)
    expected = Sphere().geodesic(s0[None], s1[None], 0.5)[0]
    assert np.degrees(np.arccos(np.clip(dominant(mid) @ expected, -1, 1))) < 0.4  # measured 0.14
    # The sun's full power arrives there, not half of it.
    near = mid.directions @ expected > np.cos(np.radians(10))
    sun_power = (dominant_power := (mid.rgb_power @ em.LUMA)[near].sum())
    assert sun_power > 0.9 * (a.rgb_power @ em.LUMA)[a.directions @ s0 > np.cos(np.radians(10))].sum()
    # A cross-fade instead has two half-strength suns at the ends and nothing in between.
    fade_dirs = np.concatenate([a.directions, b.directions])
    fade_power = np.concatenate([0.5 * a.rgb_power, 0.5 * b.rgb_power]) @ em.LUMA
    near_mid = np.degrees(np.arccos(np.clip(fade_dirs @ expected, -1, 1))) < 10
    assert fade_power[near_mid].sum() < 0.01 * dominant_power
    assert fade_power.max() < 0.6 * max((a.rgb_power @ em.LUMA).max(), (b.rgb_power @ em.LUMA).max())


@pytest.mark.parametrize("mode", ["luminance", "per_channel"])
def test_rgb_power_is_linear_in_t_and_sequences_are_continuous(mode):
    """Eq. 5 per channel: the lamps' total RGB power is (1 - s) E_k + s E_k+1 at every t,
    here with keys of different colours (an orange low sun, a white high one, a blue sky)."""
    tints = [np.array([1.0, 0.55, 0.25]), np.array([1.0, 1.0, 0.95]), np.array([0.8, 0.6, 0.4])]
    maps = []
    for (az, el), tint, k in zip([(-80, 5), (0, 50), (80, 5)], tints, range(3)):
        img = sun_map(from_az_el(az, el)) * tint * (k + 1)
        img += em.pixel_directions(128, 256)[..., 2:3].clip(0) * np.array([0.2, 0.4, 1.0])  # a blue sky
        maps.append(img)
    sets = [em.extract_lights(m, 32, mode) for m in maps]
    paths = em.interpolate_sequence(sets)
    totals = [s.total_power() for s in sets]
    for t in np.linspace(0, 2, 17):
        k = min(int(t), 1)
        s = t - k
        expect = (1 - s) * totals[k] + s * totals[k + 1]
        assert np.allclose(paths.at(t).total_power(), expect, rtol=1e-9, atol=0), t
    # Every lamp exists at every key: the key sets are reproduced exactly.
    for k, s in enumerate(sets):
        assert np.allclose(paths.at(float(k)).total_power(), s.total_power(), rtol=1e-12)


def test_lamp_rotation_keys_give_exact_great_circles(rng):
    d = rng.normal(size=(3, 40, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    d[1, 0] = d[0, 0]    # a lamp that stays put
    d[2, 1] = -d[1, 1]   # an antipodal jump
    pivots, axes, angles = em.sun_rotation_keys(d)
    for k in range(2):
        for s in (0.0, 0.25, 0.6, 1.0):
            got = em.sun_direction_from_keys(pivots[k], axes[k], (1 - s) * angles[k] + s * angles[k + 1])
            assert np.abs(got - Sphere().geodesic(d[k], d[k + 1], s)).max() < 1e-12


def rgbe_encode(img):
    """Float RGB -> RGBE bytes per pixel (Radiance's encoding: shared exponent)."""
    m = img.max(axis=-1)
    e = np.where(m > 1e-32, np.floor(np.log2(np.maximum(m, 1e-32))) + 1, -128).astype(int)
    mant = np.clip(np.floor(img / np.ldexp(1.0, e - 8)[..., None]), 0, 255)
    out = np.concatenate([mant, (e + 128)[..., None]], axis=-1).astype(np.uint8)
    out[m <= 1e-32] = 0
    return out


def rle_scanline(line):
    """New-style RLE of one scanline (W, 4): per channel, runs of equal bytes (> 3) and
    literal stretches, as Radiance writers do."""
    w = line.shape[0]
    out = bytearray([2, 2, w >> 8, w & 255])
    for c in range(4):
        ch, x = line[:, c], 0
        while x < w:
            run = 1
            while x + run < w and run < 127 and ch[x + run] == ch[x]:
                run += 1
            if run > 3:
                out += bytes([128 + run, ch[x]])
                x += run
                continue
            lit = 1
            while x + lit < w and lit < 128 and not (x + lit + 3 < w and ch[x + lit] == ch[x + lit + 1] == ch[x + lit + 2] == ch[x + lit + 3]):
                lit += 1
            out += bytes([lit]) + bytes(ch[x:x + lit])
            x += lit
    return bytes(out)


def hdr_file(path, img, axes="-Y {h} +X {w}", rle=True, header=b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n"):
    """Write img (top row first) in the orientation `axes` (scanline order per Radiance)."""
    h, w = img.shape[:2]
    rgbe = rgbe_encode(img)
    first, fast = axes.split()[0], axes.split()[2]
    if first[1] == "X":
        rgbe = rgbe.transpose(1, 0, 2)  # scanlines are columns
        x_sign, y_sign = first[0], fast[0]
    else:
        x_sign, y_sign = fast[0], first[0]
    if y_sign == "+":
        rgbe = rgbe[::-1] if first[1] == "Y" else rgbe[:, ::-1]
    if x_sign == "-":
        rgbe = rgbe[:, ::-1] if first[1] == "Y" else rgbe[::-1]
    body = b"".join(rle_scanline(line) if rle else line.tobytes() for line in rgbe)
    path.write_bytes(header + b"\n" + axes.format(h=h, w=w).encode() + b"\n" + body)
    return path


@pytest.mark.parametrize("axes", ["-Y {h} +X {w}", "+Y {h} +X {w}", "-Y {h} -X {w}", "+Y {h} -X {w}",
                                  "+X {w} -Y {h}", "-X {w} +Y {h}"])
@pytest.mark.parametrize("rle", [True, False])
def test_hdr_reader_orientations_and_encodings(tmp_path, axes, rle):
    """Every orientation header, flat and run-length encoded: the same top-row-first image
    back, to within one RGBE mantissa step (numpy 2 included: no uint8 overflow)."""
    rng = np.random.default_rng(3)
    img = rng.random((12, 40, 3)) * 100
    img[:, 10:30] = [5.0, 2.0, 1.0]        # flat stretches: real runs in the RLE
    img[2, 3] = 40000.0                     # a sun
    back = em.load(hdr_file(tmp_path / "t.hdr", img, axes, rle))
    assert back.shape == img.shape
    step = np.ldexp(1.0, (np.floor(np.log2(img.max(axis=-1))) + 1 - 8).astype(int))[..., None]
    assert (np.abs(back - img) <= step).all()


def test_hdr_reader_errors_name_the_problem(tmp_path):
    img = np.ones((8, 16, 3))
    good = hdr_file(tmp_path / "good.hdr", img).read_bytes()
    bad_magic = tmp_path / "magic.hdr"
    bad_magic.write_bytes(b"P6\n" + good[10:])
    with pytest.raises(em.EnvmapError, match="magic.hdr: not a Radiance .hdr file"):
        em.load(bad_magic)
    cut = tmp_path / "cut.hdr"
    cut.write_bytes(good[: len(good) - 20])
    with pytest.raises(em.EnvmapError, match="cut.hdr: truncated pixel data"):
        em.load(cut)
    no_header_end = tmp_path / "noend.hdr"
    no_header_end.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n")
    with pytest.raises(em.EnvmapError, match="noend.hdr: truncated header"):
        em.load(no_header_end)
    xyze = tmp_path / "xyze.hdr"
    hdr_file(xyze, img, header=b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n")
    with pytest.raises(em.EnvmapError, match="xyze.hdr: XYZE .hdr files are not supported"):
        em.load(xyze)
    weird = tmp_path / "res.hdr"
    weird.write_bytes(good.replace(b"-Y 8 +X 16", b"-Y 8 +Y 16"))
    with pytest.raises(em.EnvmapError, match="res.hdr: unsupported resolution line"):
        em.load(weird)


def test_bad_maps_name_the_problem(tmp_path):
    with pytest.raises(em.EnvmapError, match="not found"):
        em.load(tmp_path / "missing.exr")
    bad = tmp_path / "corrupt.exr"
    bad.write_bytes(b"not an exr at all")
    with pytest.raises(em.EnvmapError, match="corrupt.exr"):
        em.load(bad)
    with pytest.raises(em.EnvmapError, match="2:1, this one is 100x100"):
        em.extract_lights(np.ones((100, 100, 3)), 10)
    with pytest.raises(em.EnvmapError, match="black"):
        em.extract_lights(np.zeros((16, 32, 3)), 10)
    with pytest.raises(em.EnvmapError, match="count must be"):
        em.extract_lights(np.ones((16, 32, 3)), 0)
    img = np.ones((16, 32, 3))
    img[0, 0, 0] = np.nan
    with pytest.raises(em.EnvmapError, match="1 pixels are NaN"):
        em.validate(img, clean=False)
    cleaned, warnings = em.validate(img)
    assert cleaned[0, 0, 0] == 0 and "1 NaN" in warnings[0]


def test_split_concentrated_is_exact_and_keeps_the_sun():
    from displacement_interpolation.core import envmap as em
    h, w = 128, 256
    img = np.full((h, w, 3), 0.2)
    img[30:33, 60:63] = [4000.0, 3500.0, 3000.0]      # a small, very bright sun
    conc, resid, tau = em.split_concentrated(img, 0.01)
    assert np.array_equal(conc + resid, img) or np.abs(conc + resid - img).max() <= 1e-12 * img.max()
    lum = img @ em.LUMA
    assert (conc[lum <= tau] == 0).all() and (conc[lum > tau] > 0).all()
    # The brightest pixels above tau cover at most the requested solid angle.
    omega = np.broadcast_to(em.pixel_solid_angles(h, w), (h, w))
    assert omega[lum > tau].sum() <= 0.01
    # Colour is kept in both parts, and the concentrated light sits on the sun.
    k = (31, 61)
    assert np.allclose(conc[k] / conc[k].sum(), img[k] / img[k].sum())
    lights = em.extract_lights(conc, 4)
    sun = em.pixel_directions(h, w)[31, 61]
    strongest = lights.directions[np.argmax(lights.rgb_power @ em.LUMA)]
    assert np.degrees(np.arctan2(np.linalg.norm(np.cross(strongest, sun)), strongest @ sun)) < 1.0
    with pytest.raises(em.EnvmapError, match="solid_angle"):
        em.split_concentrated(img, 0.0)


def test_split_concentrated_takes_a_flat_sun_that_overfills_the_cap_whole():
    """A clipped sun (one flat value) covering more than the cap would leave nothing above
    the threshold; it goes whole to the concentrated part. A flat sky stays residual."""
    from displacement_interpolation.core import envmap as em
    h, w = 32, 64
    sun = em.pixel_directions(h, w)[8, 10]
    img = np.full((h, w, 3), 0.3)
    disc = np.degrees(np.arccos(np.clip(em.pixel_directions(h, w) @ sun, -1, 1))) < 6.0
    img[disc] = 3000.0
    omega = np.broadcast_to(em.pixel_solid_angles(h, w), (h, w))
    assert 0.02 < omega[disc].sum() < 0.08               # overfills the default 0.02 sr cap
    conc, resid, tau = em.split_concentrated(img)
    assert tau == pytest.approx(0.3) and np.allclose(conc[disc], 3000.0 - 0.3) and not conc[~disc].any()
    assert np.abs(conc + resid - img).max() <= 1e-12 * img.max()
    conc, resid, tau = em.split_concentrated(np.full((h, w, 3), 0.3))
    assert not conc.any() and tau == pytest.approx(0.3)


def test_visible_sun_has_one_disc_per_source_and_all_the_concentrated_energy():
    """A sun with an aureole is one disc; two studio lamps 40 degrees apart are two; a map
    without concentrated light has none (the camera then sees the maps)."""
    h = 128
    dirs = em.pixel_directions(h, 2 * h)
    sun_dir = from_az_el(30, 25)
    sky = np.full((h, 2 * h, 3), 0.3)
    angle = np.degrees(np.arccos(np.clip(dirs @ sun_dir, -1, 1)))
    sky += (5000.0 * (angle < 1.0) + 40.0 * np.exp(-angle / 2.0))[..., None] * np.array([1.0, 0.9, 0.7])
    studio = np.full((h, 2 * h, 3), 0.2)
    for az in (0, 40):
        studio[(dirs @ from_az_el(az, 30)) > np.cos(np.radians(3))] = 800.0
    overcast = np.full((h, 2 * h, 3), 1.0)
    vis = em.visible_sun([sky, studio])
    assert vis.discs.lamps == 2  # the one sun splits towards the two lamps
    one = em.visible_sun([sky, sky * 1.5])
    assert one.discs.lamps == 1
    d = one.discs.at(0.0).directions[0]
    assert np.degrees(np.arccos(np.clip(d @ sun_dir, -1, 1))) < 0.5
    conc = em.map_energy(em.split_concentrated(sky)[0])
    assert np.allclose(one.discs.at(0.0).total_power(), conc, rtol=1e-12)
    assert np.allclose(one.discs.at(0.5).total_power(), 1.25 * conc, rtol=1e-12)
    # The residual the world shows is the map with its luminance capped at tau.
    assert np.allclose(em.capped(sky, one.taus[0]) + em.split_concentrated(sky)[0], em.validate(sky)[0], rtol=1e-12)
    two = em.visible_sun([studio, studio[:, ::-1].copy()])
    assert two.discs.lamps >= 2
    assert em.visible_sun([sky, overcast]).discs is None


def test_moving_sky_conserves_energy_per_channel_and_moves_a_bump_on_the_great_circle():
    """The layered sky: the keys cross-faded at their own resolution plus a motion layer.
    Every in-between sky has (1 - t) E_a + t E_b per channel on the keys' pixel grid, the
    keys come back exactly, nothing is negative (the clamp never acts), and a bright cloud
    travels along the great circle between its two places instead of fading."""
    h = 32
    dirs = em.pixel_directions(h, 2 * h)

    def sky(d, tint):
        ang = np.degrees(np.arccos(np.clip(dirs @ d, -1, 1)))
        return (0.2 + 30 * np.exp(-0.5 * (ang / 15.0) ** 2))[..., None] * np.asarray(tint)

    p0, p1 = from_az_el(0, 20), from_az_el(80, 30)
    a, b = sky(p0, [1.0, 0.8, 0.6]), sky(p1, [0.6, 0.8, 1.0])
    energy = [em.map_energy(a), em.map_energy(b)]
    for bands in (2, 1):  # the default blends the smooth sky; one band moves all of it
        motion = em.SkyMotion(a, b, rows=32, bands=bands)
        assert np.array_equal(motion.at(0.0, h, 2 * h), a.astype(np.float32))
        assert not motion.layer(0.0).any() and not motion.layer(1.0).any()
        for t in (0.25, 0.5, 0.75):
            layer = motion.layer(t)
            assert layer.shape == (h, 2 * h, 3)  # no larger than the keys
            crossfade = (1 - t) * a + t * b
            assert (crossfade + em.sky.resize(layer.astype(np.float64), h, 2 * h)).min() >= -1e-6 * crossfade.max()
            img = motion.at(t, h, 2 * h)
            assert np.allclose(em.map_energy(img), (1 - t) * energy[0] + t * energy[1], rtol=1e-6)
            if bands == 1:  # the cloud is the whole sky here: it travels on the great circle
                peak = dirs[np.unravel_index(np.argmax(img @ em.LUMA), img.shape[:2])]
                want = Sphere().geodesic(p0[None], p1[None], t)[0]
                assert np.degrees(np.arccos(np.clip(peak @ want, -1, 1))) < 6.0  # a 5.6-degree pixel
    # Half way there is one cloud, not two half-bright ones at the ends.
    mid = motion.at(0.5, h, 2 * h) @ em.LUMA
    ends = [mid[np.unravel_index(np.argmax(d @ dirs.reshape(-1, 3).T), mid.shape)] for d in (p0[None], p1[None])]
    assert max(ends) < 0.5 * mid.max()


def test_moving_sky_through_three_keys_meets_at_each_key():
    """A sequence of three skies: one SkyMotion per segment, the layer zero at every key (each
    key is its map exactly), and no jump there: the layers either side of the middle key are
    small next to the segment's largest."""
    h = 32
    dirs = em.pixel_directions(h, 2 * h)

    def sky(d):
        ang = np.degrees(np.arccos(np.clip(dirs @ d, -1, 1)))
        return (0.3 + 20 * np.exp(-0.5 * (ang / 12.0) ** 2))[..., None] * np.ones(3)

    skies = [sky(from_az_el(az, 25)) for az in (0, 60, 120)]
    frames = [1, 9, 17]
    layers = dict(em.motion_frames(skies, frames, rows=32, bands=1))
    assert sorted(layers) == list(range(1, 18))
    for key in frames:
        assert not layers[key].any()

    def world(f):  # what the shader shows: the keys cross-faded plus the layer
        k = 0 if f < 9 else 1
        s = (f - frames[k]) / 8
        return np.maximum((1 - s) * skies[k] + s * skies[k + 1] + layers[f], 0.0)

    def step(f, g):
        return float(em.map_energy(np.abs(world(g) - world(f))).sum())

    before, after, whole = step(8, 9), step(9, 10), step(1, 17)
    assert 0.33 < before / after < 3.0  # the sky moves on through the key at its pace: no jump
    assert max(before, after) < 0.5 * whole
