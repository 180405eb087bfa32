"""Display meshes of the robot model's solids (body.hpp `Solid`), in the segment frame
(y from 0 to length along the bone). Pure Python: (vertices, faces) lists for bpy's from_pydata.

The shapes follow body.hpp exactly, so what the artist sees is what the tracker samples:
 - tapered_cylinder: elliptic cross-section with half-axes lerp(radii_base, radii_tip, y/length),
   flat end caps;
 - ellipsoid: centre (0, length/2, 0), half-axes (radii_base.x, length/2, radii_base.y);
 - capsule: radius radii_base.x, axis from y = r to y = length - r.
"""
import math

SOLID_TYPES = ("tapered_cylinder", "ellipsoid", "capsule")  # as the native bindings name them


def _ring(y, rx, rz, sectors):
    return [(rx * math.cos(2 * math.pi * i / sectors), y, rz * math.sin(2 * math.pi * i / sectors))
            for i in range(sectors)]


def _loft(rings, sectors, cap_start=None, cap_end=None):
    verts, faces = [], []
    for r in rings:
        verts += r
    for j in range(len(rings) - 1):
        a, b = j * sectors, (j + 1) * sectors
        for i in range(sectors):
            i2 = (i + 1) % sectors
            faces.append((a + i, a + i2, b + i2, b + i))
    for cap, ring_index, flip in ((cap_start, 0, True), (cap_end, len(rings) - 1, False)):
        if cap is None:
            continue
        c = len(verts)
        verts.append(cap)
        base = ring_index * sectors
        for i in range(sectors):
            i2 = (i + 1) % sectors
            faces.append((c, base + i2, base + i) if flip else (c, base + i, base + i2))
    return verts, faces


def solid_mesh(solid_type, length, radii_base, radii_tip, sectors=16, rings=8):
    """(vertices, faces) of one solid in its segment frame."""
    if solid_type not in SOLID_TYPES:
        raise ValueError(f"unknown solid type {solid_type!r}; expected one of {', '.join(SOLID_TYPES)}")
    L = max(float(length), 1e-4)
    if solid_type == "tapered_cylinder":
        rs = []
        for j in range(rings + 1):
            t = j / rings
            rs.append(_ring(t * L, (1 - t) * radii_base[0] + t * radii_tip[0],
                            (1 - t) * radii_base[1] + t * radii_tip[1], sectors))
        return _loft(rs, sectors, cap_start=(0.0, 0.0, 0.0), cap_end=(0.0, L, 0.0))
    if solid_type == "ellipsoid":
        rs = []
        for j in range(1, rings):
            a = math.pi * j / rings
            rs.append(_ring(L / 2 - L / 2 * math.cos(a), radii_base[0] * math.sin(a),
                            radii_base[1] * math.sin(a), sectors))
        return _loft(rs, sectors, cap_start=(0.0, 0.0, 0.0), cap_end=(0.0, L, 0.0))
    r = min(float(radii_base[0]), L / 2)
    half = max(2, rings // 2)
    rs = []
    for j in range(1, half + 1):  # bottom hemisphere, pole excluded
        a = 0.5 * math.pi * j / half
        rs.append(_ring(r - r * math.cos(a), r * math.sin(a), r * math.sin(a), sectors))
    for j in range(0, half):      # top hemisphere
        a = 0.5 * math.pi * j / half
        rs.append(_ring(L - r + r * math.sin(a), r * math.cos(a), r * math.cos(a), sectors))
    return _loft(rs, sectors, cap_start=(0.0, 0.0, 0.0), cap_end=(0.0, L, 0.0))
