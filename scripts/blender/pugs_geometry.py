"""Closed triangle-mesh primitives for the pugs sample generator.

Pure Python + numpy (no bpy), so the geometry can be checked outside Blender.
Every builder returns a :class:`Mesh` that is closed (each directed edge has
exactly one opposite edge) and oriented outward (positive signed volume).

All solids are built with one generic operation, :func:`loft`: a sequence of
vertex rings (a ring of ``n`` vertices, or a single "pole" vertex) stitched
together with quads.  Revolutions, swept tubes, boxes, prisms, square tubes
and superellipsoids are all lofts.
"""
import math

import numpy as np


class Mesh:
    """A triangle mesh: ``v`` (N,3) float64 vertices, ``f`` (M,3) int64 triangles."""

    def __init__(self, v=None, f=None):
        self.v = np.zeros((0, 3)) if v is None else np.asarray(v, dtype=np.float64).reshape(-1, 3)
        self.f = np.zeros((0, 3), dtype=np.int64) if f is None else np.asarray(f, dtype=np.int64).reshape(-1, 3)

    def copy(self):
        return Mesh(self.v.copy(), self.f.copy())

    def __add__(self, other):
        return Mesh(np.vstack([self.v, other.v]), np.vstack([self.f, other.f + len(self.v)]))

    def transformed(self, m):
        """Apply a 4x4 affine matrix (rotation/translation/positive scale)."""
        m = np.asarray(m, dtype=np.float64)
        v = self.v @ m[:3, :3].T + m[:3, 3]
        out = Mesh(v, self.f.copy())
        if np.linalg.det(m[:3, :3]) < 0:
            out.f = out.f[:, ::-1].copy()
        return out

    def translated(self, t):
        return Mesh(self.v + np.asarray(t, dtype=np.float64), self.f.copy())

    def flipped(self):
        return Mesh(self.v.copy(), self.f[:, ::-1].copy())

    def to_float32(self):
        """Round vertices to float32 (what the PLY stores) but keep float64 storage."""
        return Mesh(self.v.astype(np.float32).astype(np.float64), self.f.copy())

    def volume(self):
        """Signed volume by the divergence theorem (sum of origin tetrahedra), float64."""
        a, b, c = self.v[self.f[:, 0]], self.v[self.f[:, 1]], self.v[self.f[:, 2]]
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def area(self):
        a, b, c = self.v[self.f[:, 0]], self.v[self.f[:, 1]], self.v[self.f[:, 2]]
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def bbox(self):
        return self.v.min(axis=0), self.v.max(axis=0)

    def closed_and_oriented(self):
        """True if every directed edge (a,b) occurs once and (b,a) occurs once."""
        e = np.vstack([self.f[:, [0, 1]], self.f[:, [1, 2]], self.f[:, [2, 0]]])
        if np.any(e[:, 0] == e[:, 1]):
            return False
        key = e[:, 0] * (len(self.v) + 1) + e[:, 1]
        rkey = e[:, 1] * (len(self.v) + 1) + e[:, 0]
        if len(np.unique(key)) != len(key):
            return False
        return bool(np.all(np.isin(rkey, key)))

    def orient_outward(self):
        """Flip all faces if the signed volume is negative (orientation must be consistent)."""
        return self.flipped() if self.volume() < 0 else self


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def translate(t):
    m = np.eye(4)
    m[:3, 3] = t
    return m


def loft(rings, closed):
    """Stitch vertex rings into a closed, outward-oriented mesh.

    ``rings``: list of (n,3) arrays (all rings share the same n) or (1,3) poles.
    ``closed``: connect the last ring back to the first (revolutions, tori);
    otherwise the first and last entries must be poles (caps).
    """
    n = max(len(r) for r in rings)
    verts, index = [], []
    for r in rings:
        r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
        assert len(r) in (1, n)
        start = sum(len(x) for x in verts)
        verts.append(r)
        index.append(start + np.arange(len(r)))
    count = len(rings) if closed else len(rings) - 1
    tris = []
    for i in range(count):
        a_idx, b_idx = index[i], index[(i + 1) % len(rings)]
        a_pole, b_pole = len(a_idx) == 1, len(b_idx) == 1
        if a_pole and b_pole:
            continue
        for k in range(n):
            k1 = (k + 1) % n
            a, d = a_idx[0 if a_pole else k], a_idx[0 if a_pole else k1]
            b, c = b_idx[0 if b_pole else k], b_idx[0 if b_pole else k1]
            if not a_pole and not b_pole:
                tris.append((a, b, c))
                tris.append((a, c, d))
            elif a_pole:
                tris.append((a, b, c))
            else:
                tris.append((a, b, d))
    return Mesh(np.vstack(verts), np.array(tris)).orient_outward()


def revolve(profile, n=64, phase=0.0):
    """Revolve a closed (r, z) polygon around the world Z axis; r == 0 points become poles."""
    rings = []
    ang = phase + 2.0 * math.pi * np.arange(n) / n
    for r, z in profile:
        if r <= 1e-12:
            rings.append(np.array([[0.0, 0.0, z]]))
        else:
            rings.append(np.stack([r * np.cos(ang), r * np.sin(ang), np.full(n, z)], axis=1))
    return loft(rings, closed=True)


def circle_profile(rc, zc, radius, n=12):
    """A circle in the (r, z) half-plane (for tori via :func:`revolve`)."""
    t = 2.0 * math.pi * np.arange(n) / n
    return [(rc + radius * math.cos(a), zc + radius * math.sin(a)) for a in t]


def torus(major, minor, z=0.0, n_major=64, n_minor=10):
    return revolve(circle_profile(major, z, minor, n_minor), n_major)


def cylinder(p0, p1, radius, n=16):
    """Solid cylinder between points p0 and p1."""
    return sweep([p0, p1], [(radius * math.cos(a), radius * math.sin(a))
                            for a in 2 * math.pi * np.arange(n) / n])


def sweep(path, section, closed=False, up=(0.0, 0.0, 1.0)):
    """Sweep a 2D cross-section (list of (u, w) points) along a 3D polyline.

    Frames use parallel transport starting from ``up``; open paths get flat caps.
    The section point (u, w) maps to ``P + u*N + w*B``.
    """
    path = np.asarray(path, dtype=np.float64)
    sec = np.asarray(section, dtype=np.float64)
    m = len(path)
    tang = np.zeros_like(path)
    for i in range(m):
        if closed:
            d = path[(i + 1) % m] - path[i - 1]
        else:
            d = path[min(i + 1, m - 1)] - path[max(i - 1, 0)]
        tang[i] = d / np.linalg.norm(d)
    up = np.asarray(up, dtype=np.float64)
    nrm = up - tang[0] * np.dot(up, tang[0])
    if np.linalg.norm(nrm) < 1e-8:
        nrm = np.cross(tang[0], [1.0, 0.0, 0.0])
    nrm /= np.linalg.norm(nrm)
    rings = []
    for i in range(m):
        if i > 0:
            nrm = nrm - tang[i] * np.dot(nrm, tang[i])
            nrm /= np.linalg.norm(nrm)
        bin_ = np.cross(tang[i], nrm)
        rings.append(path[i] + np.outer(sec[:, 0], nrm) + np.outer(sec[:, 1], bin_))
    if closed:
        return loft(rings, closed=True)
    return loft([path[:1]] + rings + [path[-1:]], closed=False)


def ellipse_section(a, b, n=16):
    t = 2 * math.pi * np.arange(n) / n
    return [(a * math.cos(x), b * math.sin(x)) for x in t]


def prism(polygon_xy, z0, z1):
    """Extrude a convex (or star-shaped about its centroid) xy polygon from z0 to z1."""
    p = np.asarray(polygon_xy, dtype=np.float64)
    c = p.mean(axis=0)
    ring = lambda z: np.column_stack([p, np.full(len(p), z)])
    return loft([[[c[0], c[1], z0]], ring(z0), ring(z1), [[c[0], c[1], z1]]], closed=False)


def box(lo, hi):
    """Axis-aligned box from corner lo to corner hi."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    return prism([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z0, z1)


def hexahedron(c):
    """Convex hexahedron from 8 corners: c[0:4] bottom quad, c[4:8] top quad (same winding)."""
    c = np.asarray(c, dtype=np.float64)
    return loft([c[:4].mean(axis=0)[None], c[:4], c[4:], c[4:].mean(axis=0)[None]], closed=False)


def rounded_rect(sx, sy, radius, seg=8):
    """Polygon of a rounded rectangle centred at the origin (counter-clockwise)."""
    pts = []
    hx, hy = sx / 2 - radius, sy / 2 - radius
    for cx, cy, a0 in ((hx, hy, 0), (-hx, hy, 90), (-hx, -hy, 180), (hx, -hy, 270)):
        for k in range(seg + 1):
            a = math.radians(a0 + 90.0 * k / seg)
            pts.append((cx + radius * math.cos(a), cy + radius * math.sin(a)))
    return pts


def square_tube(p_lo, size, wall, length, axis="z"):
    """Hollow rectangular tube (genus 1) from corner p_lo along an axis; size = outer (a, b)."""
    a, b = size
    outer = [(0, 0), (a, 0), (a, b), (0, b)]
    inner = [(wall, wall), (a - wall, wall), (a - wall, b - wall), (wall, b - wall)]
    ring = lambda poly, t: np.array([(u, w, t) for u, w in poly], dtype=np.float64)
    mesh = loft([ring(outer, 0.0), ring(outer, length), ring(inner, length), ring(inner, 0.0)],
                closed=True)
    u, w, t = mesh.v[:, 0], mesh.v[:, 1], mesh.v[:, 2]
    v = {"z": (u, w, t), "x": (t, u, w), "y": (u, t, w)}[axis]
    return Mesh(np.column_stack(v) + np.asarray(p_lo, dtype=np.float64), mesh.f.copy()).orient_outward()


def superellipsoid(a, b, c, e_vert, e_horiz, nu=64, nv=32, center=(0.0, 0.0, 0.0)):
    """Superellipsoid |x/a|^(2/eh)... with exponents e_vert (latitude) and e_horiz (longitude)."""
    def spow(x, e):
        return np.sign(x) * np.abs(x) ** e
    rings = [np.array([[0.0, 0.0, -c]])]
    lon = 2 * math.pi * np.arange(nu) / nu
    for j in range(1, nv):
        lat = -math.pi / 2 + math.pi * j / nv
        cl, sl = spow(math.cos(lat), e_vert), spow(math.sin(lat), e_vert)
        rings.append(np.stack([a * cl * spow(np.cos(lon), e_horiz),
                               b * cl * spow(np.sin(lon), e_horiz),
                               np.full(nu, c * sl)], axis=1))
    rings.append(np.array([[0.0, 0.0, c]]))
    return loft(rings, closed=False).translated(center)


def merge(meshes):
    out = Mesh()
    for m in meshes:
        out = out + m
    return out


def sample_surface(mesh, count, seed=0):
    """Area-weighted deterministic surface samples: (points (count,3), face index (count,))."""
    rng = np.random.default_rng(seed)
    a, b, c = mesh.v[mesh.f[:, 0]], mesh.v[mesh.f[:, 1]], mesh.v[mesh.f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    fi = rng.choice(len(area), size=count, p=area / area.sum())
    u, w = rng.random(count), rng.random(count)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    p = a[fi] + u[:, None] * (b[fi] - a[fi]) + w[:, None] * (c[fi] - a[fi])
    return p, fi
