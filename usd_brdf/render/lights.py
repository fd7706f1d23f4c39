"""UsdLux lights as the tracer sees them: sample toward a point, and find by a ray.

Radiance is UsdLux's: ``intensity * 2^exposure * color`` in W/(m^2 sr) (scene-linear
RGB); with ``normalize`` a sphere or rect light divides it by its area, and a distant
light's value becomes the irradiance it gives a surface facing it. Directions are
world space; ``wi`` points from the shaded point toward the light.

Every light implements

* ``sample(p, u1, u2) -> (wi, dist, radiance, pdf)``: pdf per steradian; ``dist`` is
  ``inf`` for lights at infinity; pdf 0 means no sample;
* ``intersect(o, d) -> (t, radiance)`` for rays found by BSDF sampling (``t = inf``
  where missed; lights at infinity answer only for rays that miss all geometry);
* ``pdf(p, wi, t)``: the density ``sample`` would have given that direction;
* lights at infinity also give ``miss(d) -> (radiance, pdf)`` for escaped rays.

A DistantLight of angle 0 is a delta light (``delta`` True): it is only reached by
``sample``, with pdf 1 standing for the delta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .environment import Environment
from .sampling import uniform_cone, uniform_cone_pdf


def _frame_z(axis: np.ndarray) -> np.ndarray:
    """Rows (t, b, axis): an orthonormal frame whose third row is ``axis``."""
    from ..frames import local_frame

    return local_frame(axis[None, :], np.array([[1.0, 0.0, 0.0]]))[0]


@dataclass(frozen=True)
class DomeLight:
    environment: Environment
    name: str = "dome"
    delta = False
    infinite = True

    def sample(self, p, u1, u2):
        wi, radiance, pdf = self.environment.sample(u1, u2)
        return wi, np.full(len(p), np.inf), radiance, pdf

    def intersect(self, o, d):
        return np.full(len(o), np.inf), self.environment.eval(d)

    def pdf(self, p, wi, t):
        return self.environment.pdf(wi)

    def miss(self, d):
        """Radiance and sampling density for rays that left the scene along ``d`` (one lookup)."""
        return self.environment.eval_pdf(d)



@dataclass(frozen=True)
class DistantLight:
    """Light arriving from ``direction`` (toward the light; the prim's +Z) within a cone of
    angular *diameter* ``angle_deg``; ``radiance`` of the disk (or irradiance when delta)."""

    direction: np.ndarray
    radiance: np.ndarray
    angle_deg: float
    name: str = "distant"
    infinite = True

    @property
    def delta(self) -> bool:
        return self.angle_deg <= 0.0

    @property
    def cos_max(self) -> float:
        return float(np.cos(np.radians(0.5 * self.angle_deg)))

    def sample(self, p, u1, u2):
        n = len(p)
        if self.delta:
            return (np.broadcast_to(self.direction, (n, 3)).copy(), np.full(n, np.inf),
                    np.broadcast_to(self.radiance, (n, 3)).copy(), np.ones(n))
        local = uniform_cone(u1, u2, self.cos_max)
        wi = local @ _frame_z(self.direction)
        return wi, np.full(n, np.inf), np.broadcast_to(self.radiance, (n, 3)).copy(), \
            np.full(n, uniform_cone_pdf(self.cos_max))

    def intersect(self, o, d):
        n = len(o)
        if self.delta:
            return np.full(n, np.inf), np.zeros((n, 3))
        inside = d @ self.direction >= self.cos_max
        return np.full(n, np.inf), np.where(inside[:, None], self.radiance, 0.0)

    def pdf(self, p, wi, t):
        if self.delta:
            return np.zeros(len(p))
        return np.where(wi @ self.direction >= self.cos_max, uniform_cone_pdf(self.cos_max), 0.0)

    def miss(self, d):
        _, radiance = self.intersect(d, d)
        return radiance, self.pdf(d, d, None)



@dataclass(frozen=True)
class SphereLight:
    """A sphere emitting ``radiance`` outward from every point of its surface."""

    center: np.ndarray
    radius: float
    radiance: np.ndarray
    name: str = "sphere"
    delta = False
    infinite = False

    def sample(self, p, u1, u2):
        to_c = self.center[None, :] - p
        dist_c = np.linalg.norm(to_c, axis=1)
        outside = dist_c > self.radius * (1.0 + 1e-6)
        sin2 = np.minimum((self.radius / np.maximum(dist_c, 1e-300)) ** 2, 1.0)
        cos_max = np.sqrt(np.maximum(1.0 - sin2, 0.0))
        cos_t = 1.0 - u1 * (1.0 - cos_max)
        sin_t = np.sqrt(np.maximum(1.0 - cos_t ** 2, 0.0))
        phi = 2.0 * np.pi * u2
        axis = to_c / np.maximum(dist_c, 1e-300)[:, None]
        from ..frames import local_frame

        frames = local_frame(axis, np.broadcast_to(np.array([1.0, 0.0, 0.0]), axis.shape))
        local = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)
        wi = np.einsum("nj,nji->ni", local, frames)
        t, _ = self._hit(p, wi)
        pdf = np.where(outside & np.isfinite(t), 1.0 / (2.0 * np.pi * np.maximum(1.0 - cos_max, 1e-12)), 0.0)
        return wi, np.where(np.isfinite(t), t, 0.0), np.broadcast_to(self.radiance, (len(p), 3)).copy(), pdf

    def _hit(self, o, d):
        oc = o - self.center[None, :]
        b = np.sum(oc * d, axis=1)
        c = np.sum(oc * oc, axis=1) - self.radius ** 2
        disc = b * b - c
        sq = np.sqrt(np.maximum(disc, 0.0))
        t0, t1 = -b - sq, -b + sq
        t = np.where(t0 > 1e-7, t0, np.where(t1 > 1e-7, t1, np.inf))
        return np.where(disc >= 0.0, t, np.inf), c < 0.0

    def intersect(self, o, d):
        t, _ = self._hit(o, d)
        return t, np.where(np.isfinite(t)[:, None], self.radiance, 0.0)

    def pdf(self, p, wi, t):
        dist_c = np.linalg.norm(self.center[None, :] - p, axis=1)
        outside = dist_c > self.radius * (1.0 + 1e-6)
        sin2 = np.minimum((self.radius / np.maximum(dist_c, 1e-300)) ** 2, 1.0)
        cos_max = np.sqrt(np.maximum(1.0 - sin2, 0.0))
        return np.where(outside & np.isfinite(t), 1.0 / (2.0 * np.pi * np.maximum(1.0 - cos_max, 1e-12)), 0.0)



@dataclass(frozen=True)
class RectLight:
    """A one-sided rectangle: ``center``, half-edge vectors ``ex``, ``ey`` (the prim's X
    and Y times half its width and height) emitting toward ``-normal`` (the prim's -Z)."""

    center: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    radiance: np.ndarray
    name: str = "rect"
    delta = False
    infinite = False

    @property
    def emit_normal(self) -> np.ndarray:
        n = np.cross(self.ex, self.ey)
        return -n / np.linalg.norm(n)

    @property
    def area(self) -> float:
        return float(4.0 * np.linalg.norm(np.cross(self.ex, self.ey)))

    def sample(self, p, u1, u2):
        q = self.center[None, :] + (2.0 * u1 - 1.0)[:, None] * self.ex + (2.0 * u2 - 1.0)[:, None] * self.ey
        v = q - p
        dist = np.linalg.norm(v, axis=1)
        wi = v / np.maximum(dist, 1e-300)[:, None]
        cos_l = -(wi @ self.emit_normal)
        ok = cos_l > 1e-9
        pdf = np.where(ok, dist ** 2 / (self.area * np.maximum(cos_l, 1e-300)), 0.0)
        return wi, dist, np.where(ok[:, None], self.radiance, 0.0), pdf

    def _hit(self, o, d):
        n = self.emit_normal
        denom = d @ n
        t = ((self.center[None, :] - o) @ n) / np.where(np.abs(denom) > 1e-12, denom, 1e-12)
        q = o + t[:, None] * d - self.center[None, :]
        a = (q @ self.ex) / np.dot(self.ex, self.ex)
        b = (q @ self.ey) / np.dot(self.ey, self.ey)
        hit = (t > 1e-7) & (np.abs(a) <= 1.0) & (np.abs(b) <= 1.0) & (denom < 0.0)   # front side only
        return np.where(hit, t, np.inf), -denom

    def intersect(self, o, d):
        t, _ = self._hit(o, d)
        return t, np.where(np.isfinite(t)[:, None], self.radiance, 0.0)

    def pdf(self, p, wi, t):
        cos_l = -(wi @ self.emit_normal)
        return np.where(np.isfinite(t) & (cos_l > 1e-9), t ** 2 / (self.area * np.maximum(cos_l, 1e-300)), 0.0)

