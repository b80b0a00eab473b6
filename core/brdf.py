"""BRDF interpolation (the paper's §5.2): slice by slice on the sphere.

A BRDF is interpolated one incoming direction at a time: the slice f(w_o) = rho(w_i, w_o)
cos(theta_o) over the outgoing directions is cosine-weighted (so its integral is the albedo),
remapped by log(1 + x) (more weight to low intensities, and energy never above the inputs':
the remap is concave), fitted with Gaussians on the sphere and displaced along great circles
with the squared geodesic cost. Wavelengths are independent; one channel is shown here.

The Ashikhmin-Shirley anisotropic model (2000) gives inputs whose in-between is known: two
brushed metals that differ only in the anisotropy angle, and the model at the interpolated
angle as the reference (the paper's Fig. 1, 8 and 9).
"""
import numpy as np

from . import checks, transport
from .errors import InterpolationError
from .interpolate import DisplacementInterpolation

__all__ = ["ashikhmin_shirley", "hemisphere", "direction", "SliceInterpolation", "w2"]


def direction(elevation_deg, azimuth_deg=0.0):
    """The unit vector at an elevation above the surface (z up) and an azimuth from +x."""
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def hemisphere(n):
    """n near-uniform unit vectors over the upper hemisphere (a Fibonacci spiral), each
    standing for 2 pi / n steradians."""
    n = checks.integer(n, "n", InterpolationError, low=1)
    k = np.arange(n) + 0.5
    z = 1.0 - k / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def ashikhmin_shirley(wi, wo, nu=100.0, nv=10.0, specular=0.05, diffuse=0.0, angle_deg=0.0):
    """The Ashikhmin-Shirley BRDF rho(wi, wo) for a surface with normal +z whose tangent
    (the n_u direction) is turned by ``angle_deg`` about the normal. ``wi``: (3,) or (N, 3),
    ``wo``: (N, 3), unit vectors; zero below the horizon."""
    wi = np.broadcast_to(np.asarray(wi, float), np.shape(wo))
    wo = np.asarray(wo, float)
    h = wi + wo
    h /= np.maximum(np.linalg.norm(h, axis=1), 1e-300)[:, None]
    a = np.radians(angle_deg)
    u = np.array([np.cos(a), np.sin(a), 0.0])
    v = np.array([-np.sin(a), np.cos(a), 0.0])
    hn, hu, hv = h[:, 2], h @ u, h @ v
    cos_i, cos_o = wi[:, 2], wo[:, 2]
    kh = np.einsum("ij,ij->i", wi, h)
    sin2 = np.maximum(1.0 - hn * hn, 1e-300)
    exponent = (nu * hu * hu + nv * hv * hv) / sin2
    fresnel = specular + (1.0 - specular) * (1.0 - kh) ** 5
    spec = np.sqrt((nu + 1) * (nv + 1)) / (8 * np.pi) * np.power(np.maximum(hn, 0.0), exponent) \
        / np.maximum(kh * np.maximum(cos_i, cos_o), 1e-300) * fresnel
    diff = 28 * diffuse / (23 * np.pi) * (1 - specular) * (1 - (1 - cos_i / 2) ** 5) * (1 - (1 - cos_o / 2) ** 5)
    return np.where((cos_i > 0) & (cos_o > 0), spec + diff, 0.0)


class SliceInterpolation:
    """Displacement interpolation between two slices of BRDFs for one incoming direction.

    Parameters
    ----------
    directions : array_like, shape (n, 3)
        Outgoing directions (unit vectors, upper hemisphere) where both slices are sampled.
    slice_a, slice_b : array_like, shape (n,)
        The cosine-weighted slices rho(w_i, w_o) cos(theta_o), >= 0.
    neighbor, bands
        As for :class:`core.interpolate.DisplacementInterpolation` (the paper: the 5th
        nearest neighbour, one band).
    """

    def __init__(self, directions, slice_a, slice_b, *, neighbor=5, bands=1, **kwargs):
        self.directions = checks.array(directions, "directions", InterpolationError, ndims=(2,))
        a = checks.array(slice_a, "slice_a", InterpolationError, ndims=(1,))
        b = checks.array(slice_b, "slice_b", InterpolationError, ndims=(1,))
        if self.directions.shape[1] != 3 or a.shape[0] != self.directions.shape[0] or b.shape != a.shape:
            raise InterpolationError(f"directions (n, 3) and two slices (n,) expected, got {self.directions.shape}, "
                                     f"{a.shape} and {b.shape}")
        if (a < 0).any() or (b < 0).any():
            raise InterpolationError("BRDF slices must be >= 0")
        self.di = DisplacementInterpolation(self.directions, np.log1p(a), self.directions, np.log1p(b),
                                            manifold="sphere", neighbor=neighbor, bands=bands, **kwargs)

    def remapped(self, t, points=None):
        """log(1 + f_t): the transported quantity, at ``points`` (default: the directions)."""
        q = self.directions if points is None else points
        return np.maximum(self.di.evaluate(t, q), 0.0)

    def at(self, t, points=None):
        """The interpolated cosine-weighted slice f_t = exp(h_t) - 1 at ``points``."""
        return np.expm1(self.remapped(t, points))


def w2(directions, f, g):
    """The 2-Wasserstein distance (radians) between two slices as distributions on the
    sphere (each normalised to mass 1; squared geodesic cost; exact)."""
    f = np.asarray(f, float)
    g = np.asarray(g, float)
    if f.sum() <= 0 or g.sum() <= 0:
        raise InterpolationError("both slices need positive mass for a Wasserstein distance")
    res = transport.solve(f / f.sum(), g / g.sum(), directions, directions, metric="sphere", p=2)
    return float(np.sqrt(max(res.cost, 0.0)))


def anisotropic_validation(times=(0.25, 0.5, 0.75), samples=2000, elevation_deg=45.0, angles_deg=(0.0, 60.0),
                           nu=400.0, nv=20.0, specular=0.9, neighbor=5, progress=None, cancel=None):
    """The paper's Fig. 9 on its Fig. 8 inputs: two Ashikhmin-Shirley brushed metals that
    differ only in the anisotropy angle, one slice (light at ``elevation_deg``), interpolated
    by displacement and by linear blending, against the model at the interpolated angle.

    Returns a dict: the interpolation (``slices``: SliceInterpolation), ``directions``, and
    per t: W2 to the reference of ours and of the linear blend (radians), their ratio, W2 of
    ours to either input over W2 between the inputs (linear in t: t and 1 - t), the same on
    the transported quantity log(1 + f), and the energy of ours over the linear blend's (at
    most 1: the concave remap)."""
    dirs = hemisphere(samples)
    wi = direction(elevation_deg)

    def model(angle):
        return ashikhmin_shirley(wi, dirs, nu, nv, specular, angle_deg=angle) * dirs[:, 2]

    a, b = model(angles_deg[0]), model(angles_deg[1])
    si = SliceInterpolation(dirs, a, b, neighbor=neighbor, progress=progress, cancel=cancel)
    apart, apart_log = w2(dirs, a, b), w2(dirs, np.log1p(a), np.log1p(b))
    rows = []
    for t in times:
        ours, linear = si.at(t), (1 - t) * a + t * b
        reference = model((1 - t) * angles_deg[0] + t * angles_deg[1])
        e_ours, e_lin = w2(dirs, ours, reference), w2(dirs, linear, reference)
        logs = si.remapped(t)
        rows.append({"t": t, "w2_ours": e_ours, "w2_linear": e_lin, "ratio": e_lin / max(e_ours, 1e-300),
                     "to_a": w2(dirs, ours, a) / apart, "to_b": w2(dirs, ours, b) / apart,
                     "log_to_a": w2(dirs, logs, np.log1p(a)) / apart_log,
                     "log_to_b": w2(dirs, logs, np.log1p(b)) / apart_log,
                     "energy": float(ours.sum() / linear.sum())})
    return {"slices": si, "directions": dirs, "incoming": wi, "w2_inputs": apart, "rows": rows,
            "fit_residuals": [float(r) for _, _, fa, fb in si.di.fit_residuals for r in (fa, fb)],
            "model": lambda angle, points: ashikhmin_shirley(wi, points, nu, nv, specular, angle_deg=angle)
            * np.asarray(points)[:, 2]}
