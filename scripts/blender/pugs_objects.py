"""Catalogue of procedurally modelled household objects (real-world size, metres, Z up).

Each builder returns a dict::

    {"id", "description", "parts": [Part...], "cavities": [{"name", "mesh"}]}

A part is ``{"name", "mat" (key into materials.json), "look" (appearance dict), "mesh"}``.
Parts never overlap each other (they may touch); every part mesh is closed and
outward oriented.  Cavities are explicitly modelled closed meshes of the space a
container holds, capped flat at its rim or closed by its lid; they are disjoint
from the parts and define ``enclosed_volume = pure_volume + sum(cavity volumes)``.

``boolean(a, b, op)`` is supplied by the caller (Blender's exact boolean solver)
for the few places where a part must hug a curved surface or be fused.
"""
import math

import numpy as np

import pugs_geometry as g


def part(name, mat, look, mesh):
    return {"name": name, "mat": mat, "look": look, "mesh": mesh}


# --------------------------------------------------------------------------- shipped objects

def mug(boolean):
    """Glazed stoneware mug, 82 mm diameter, 95 mm tall, handle fused to the wall."""
    r_out, r_in, h, base = 0.041, 0.0365, 0.095, 0.006
    body_profile = [(0.0, 0.0), (0.035, 0.0), (0.038, 0.0008), (0.0402, 0.003), (r_out, 0.006),
                    (r_out, h - 0.0015), (r_out - 0.0008, h), (r_in + 0.0008, h), (r_in, h - 0.0015),
                    (r_in, base + 0.002), (r_in - 0.002, base), (0.0, base)]
    body = g.revolve(body_profile, 72)
    t = np.linspace(-math.pi / 2, math.pi / 2, 25)
    x0, ax, zc, bz = r_out - 0.0025, 0.027, 0.05, 0.027
    path = np.column_stack([x0 + ax * np.cos(t), np.zeros_like(t), zc + bz * np.sin(t)])
    # section (u along the path normal, w along y); the path starts at the bottom
    handle = g.sweep(path, g.ellipse_section(0.0042, 0.0070, 16), up=(1.0, 0.0, 0.0))
    mugm = boolean(body, handle, "UNION")
    cavity = g.revolve([(0.0, base), (r_in - 0.002, base), (r_in, base + 0.002), (r_in, h - 0.0015),
                        (r_in + 0.0008, h), (0.0, h)], 72)
    look = {"shader": "ceramic", "color": [0.72, 0.16, 0.12], "speckle": [0.95, 0.93, 0.88]}
    return {"id": "pugs_mug_0001",
            "description": "a glazed red stoneware coffee mug with a loop handle",
            "parts": [part("mug", "ceramic_stoneware", look, mugm)],
            "cavities": [{"name": "mug interior, capped at the rim", "mesh": cavity}]}


def stool(boolean):
    """Bar-height-less stool: round beech seat, four black steel tube legs, rubber feet."""
    seat_r, seat_z0, seat_z1 = 0.165, 0.42, 0.45
    seat = g.revolve([(0.0, seat_z0), (seat_r - 0.004, seat_z0), (seat_r, seat_z0 + 0.004),
                      (seat_r, seat_z1 - 0.004), (seat_r - 0.004, seat_z1), (0.0, seat_z1)], 96)
    legs, feet = [], []
    leg_ro, leg_ri, foot_h = 0.0125, 0.011, 0.02
    for k in range(4):
        a = math.pi / 4 + k * math.pi / 2
        c = np.array([0.115 * math.cos(a), 0.115 * math.sin(a), 0.0])
        tube = g.revolve([(leg_ri, foot_h), (leg_ro, foot_h), (leg_ro, seat_z0), (leg_ri, seat_z0)], 24)
        legs.append(tube.translated(c))
        foot = g.revolve([(0.0, 0.0), (0.0125, 0.0), (0.0135, 0.003), (0.0135, foot_h),
                          (0.0, foot_h)], 24)
        feet.append(foot.translated(c))
    return {"id": "pugs_stool_0002",
            "description": "a round wooden stool with four black metal tube legs and rubber feet",
            "parts": [part("seat", "wood_beech", {"shader": "wood", "color": [0.62, 0.42, 0.24],
                                                   "color2": [0.45, 0.28, 0.14], "rings": "z"}, seat),
                      part("legs", "steel_carbon", {"shader": "painted_metal",
                                                     "color": [0.03, 0.03, 0.035]}, g.merge(legs)),
                      part("feet", "rubber_soft", {"shader": "rubber",
                                                   "color": [0.12, 0.12, 0.12]}, g.merge(feet))],
            "cavities": []}


def pan(boolean):
    """Carbon-steel frying pan, 26 cm rim, with a phenolic handle hugging the wall."""
    t_wall, r_b, r_t, h = 0.0025, 0.095, 0.13, 0.05
    outer = [(0.0, 0.0), (r_b - 0.01, 0.0), (r_b, 0.004), (r_t, h)]
    inner = [(r_t - t_wall * 1.2, h), (r_b - t_wall * 0.6, 0.004 + t_wall), (r_b - 0.011, t_wall),
             (0.0, t_wall)]
    body = g.revolve(outer + inner, 96)
    filled = g.revolve(outer + [(0.0, h)], 96)
    cavity = g.revolve(inner[::-1] + [(0.0, h)], 96)
    # handle: tapered bar rising at 12 degrees, starting inside the wall, then cut by the body
    ang = math.radians(12.0)
    def sec(x, w, hh):
        zc = 0.038 + (x - 0.12) * math.tan(ang)
        return [(x, -w / 2, zc - hh / 2), (x, w / 2, zc - hh / 2), (x, w / 2, zc + hh / 2), (x, -w / 2, zc + hh / 2)]
    raw = g.hexahedron(sec(0.105, 0.026, 0.02) + sec(0.33, 0.032, 0.016))
    handle = boolean(raw, filled, "DIFFERENCE")
    return {"id": "pugs_pan_0003",
            "description": "a black carbon steel frying pan with a black plastic handle",
            "parts": [part("pan body", "steel_carbon", {"shader": "metal", "color": [0.16, 0.16, 0.17],
                                                        "roughness": 0.35}, body),
                      part("handle", "phenolic", {"shader": "plastic", "color": [0.02, 0.02, 0.02],
                                                  "roughness": 0.35}, handle)],
            "cavities": [{"name": "pan interior, capped at the rim", "mesh": cavity}]}


# --------------------------------------------------------------------------- full set

def bottle(boolean):
    """Green soda-lime glass bottle, 28 cm tall, open neck."""
    outer = [(0.0, 0.0), (0.030, 0.0), (0.035, 0.004), (0.036, 0.012), (0.036, 0.17), (0.033, 0.195),
             (0.022, 0.222), (0.0145, 0.245), (0.0135, 0.27), (0.0152, 0.272), (0.0152, 0.28)]
    inner = [(0.0105, 0.28), (0.0105, 0.27), (0.0112, 0.245), (0.0195, 0.222), (0.0302, 0.195),
             (0.0332, 0.17), (0.0332, 0.012), (0.026, 0.008), (0.012, 0.016), (0.0, 0.018)]
    glass = g.revolve(outer + inner, 64)
    cavity = g.revolve([(0.0, 0.018), (0.012, 0.016), (0.026, 0.008), (0.0332, 0.012), (0.0332, 0.17),
                        (0.0302, 0.195), (0.0195, 0.222), (0.0112, 0.245), (0.0105, 0.27),
                        (0.0105, 0.28), (0.0, 0.28)], 64)
    return {"id": "pugs_bottle_0004", "description": "an empty green glass wine bottle",
            "parts": [part("bottle", "glass_sodalime", {"shader": "glass", "color": [0.25, 0.6, 0.3],
                                                        "roughness": 0.0}, glass)],
            "cavities": [{"name": "bottle interior, capped at the mouth", "mesh": cavity}]}


def cutting_board(boolean):
    """Maple cutting board 38 x 25 x 2 cm with rounded corners and a bevelled top edge."""
    p_lo = g.rounded_rect(0.38, 0.25, 0.03, 8)
    p_hi = g.rounded_rect(0.372, 0.242, 0.026, 8)
    ring = lambda p, z: np.column_stack([np.asarray(p), np.full(len(p), z)])
    board = g.loft([[[0, 0, 0.0]], ring(p_lo, 0.0), ring(p_lo, 0.016), ring(p_hi, 0.02), [[0, 0, 0.02]]],
                   closed=False)
    return {"id": "pugs_cuttingboard_0005", "description": "a rectangular maple wood cutting board",
            "parts": [part("board", "wood_maple", {"shader": "wood", "color": [0.80, 0.62, 0.42],
                                                   "color2": [0.66, 0.46, 0.28], "rings": "x"}, board)],
            "cavities": []}


def storage_box(boolean):
    """Polypropylene storage box 40 x 30 x 22 cm with a lid."""
    sx, sy, h, wall = 0.40, 0.30, 0.22, 0.003
    o = g.rounded_rect(sx, sy, 0.02, 6)
    i = g.rounded_rect(sx - 2 * wall, sy - 2 * wall, 0.02 - wall, 6)
    ring = lambda p, z: np.column_stack([np.asarray(p), np.full(len(p), z)])
    # closed profile: bottom outer -> top rim -> inner wall -> inner floor
    body = g.loft([[[0, 0, 0.0]], ring(o, 0.0), ring(o, h), ring(i, h), ring(i, wall), [[0, 0, wall]]],
                  closed=False)
    lo = g.rounded_rect(sx + 0.01, sy + 0.01, 0.025, 6)
    lid = g.loft([[[0, 0, h]], ring(lo, h), ring(lo, h + 0.012), [[0, 0, h + 0.012]]], closed=False)
    cavity = g.loft([[[0, 0, wall]], ring(i, wall), ring(i, h), [[0, 0, h]]], closed=False)
    return {"id": "pugs_storagebox_0006",
            "description": "a blue plastic storage box with a closed lid",
            "parts": [part("box", "polypropylene", {"shader": "plastic", "color": [0.10, 0.30, 0.65],
                                                    "roughness": 0.55}, body),
                      part("lid", "polypropylene", {"shader": "plastic", "color": [0.05, 0.12, 0.35],
                                                    "roughness": 0.15}, lid)],
            "cavities": [{"name": "box interior below the lid", "mesh": cavity}]}


def pot(boolean):
    """Stainless steel stock pot (20 cm) with two loop handles, glass lid and plastic knob."""
    r_o, r_i, h, base = 0.100, 0.099, 0.12, 0.004
    outer = [(0.0, 0.0), (0.094, 0.0), (r_o, 0.006), (r_o, h)]
    inner = [(r_i, h), (r_i, base + 0.002), (0.097, base), (0.0, base)]
    body = g.revolve(outer + inner, 96)
    filled = g.revolve(outer + [(0.0, h)], 96)
    handles = []
    for s in (1.0, -1.0):
        t = np.linspace(0, math.pi, 17)
        path = np.column_stack([s * (0.097 + 0.028 * np.sin(t)), 0.03 * np.cos(t), np.full_like(t, 0.10)])
        raw = g.sweep(path, g.ellipse_section(0.0045, 0.0045, 12), up=(0.0, 0.0, 1.0))
        handles.append(boolean(raw, filled, "DIFFERENCE"))
    lid = g.revolve([(0.0, 0.136), (0.05, 0.133), (0.09, 0.126), (0.102, 0.1235), (0.102, 0.12),
                     (0.095, 0.12), (0.05, 0.129), (0.0, 0.132)], 96)
    knob = g.revolve([(0.0, 0.136), (0.008, 0.136), (0.006, 0.146), (0.016, 0.150), (0.017, 0.155),
                      (0.012, 0.158), (0.0, 0.158)], 32)
    cavity = g.revolve([(0.0, base), (0.097, base), (r_i, base + 0.002), (r_i, h), (0.095, 0.12),
                        (0.05, 0.129), (0.0, 0.132)], 96)
    steel = {"shader": "metal", "color": [0.85, 0.85, 0.86], "roughness": 0.22, "brushed": True}
    return {"id": "pugs_pot_0007",
            "description": "a stainless steel cooking pot with a glass lid",
            "parts": [part("pot body", "steel_stainless", steel, body),
                      part("handles", "steel_stainless", steel, g.merge(handles)),
                      part("lid", "glass_sodalime", {"shader": "glass", "color": [0.9, 0.95, 0.95],
                                                     "roughness": 0.05}, lid),
                      part("knob", "phenolic", {"shader": "plastic", "color": [0.02, 0.02, 0.02],
                                                "roughness": 0.3}, knob)],
            "cavities": [{"name": "pot interior below the lid", "mesh": cavity}]}


def shelf(boolean):
    """Open shelf 80 x 30 x 90 cm: black steel square-tube frame (1.5 mm wall) with pine slats."""
    W, D, H, p = 0.80, 0.30, 0.90, 0.025
    frame, slats = [], []
    for sx in (-1, 1):
        for sy in (-1, 1):
            x0 = W / 2 - p if sx > 0 else -W / 2
            y0 = D / 2 - p if sy > 0 else -D / 2
            frame.append(g.square_tube((x0, y0, 0.0), (p, p), 0.0015, H, "z"))
    for zl in (0.10, 0.45, 0.80):
        for sx in (-1, 1):
            x0 = W / 2 - p if sx > 0 else -W / 2
            frame.append(g.square_tube((x0, -D / 2 + p, zl - 0.0125), (p, 0.025), 0.0015, D - 2 * p, "y"))
        for k in range(5):
            y0 = -0.12 + k * 0.05
            slats.append(g.box((-W / 2, y0, zl + 0.0125), (W / 2, y0 + 0.04, zl + 0.0305)))
    for sy in (-1, 1):  # back/front top stretchers
        y0 = D / 2 - p if sy > 0 else -D / 2
        frame.append(g.square_tube((-W / 2 + p, y0, H - 0.02), (p, 0.02), 0.0015, W - 2 * p, "x"))
    return {"id": "pugs_shelf_0008",
            "description": "an open shelf with a black metal frame and wooden slat shelves",
            "parts": [part("frame", "steel_carbon", {"shader": "painted_metal", "color": [0.02, 0.02, 0.02]},
                           g.merge(frame)),
                      part("slats", "wood_pine", {"shader": "wood", "color": [0.86, 0.70, 0.50],
                                                  "color2": [0.74, 0.55, 0.34], "rings": "x"}, g.merge(slats))],
            "cavities": []}


def wire_basket(boolean):
    """Round chrome wire basket, 26 cm diameter, 12 cm tall."""
    R, rw, ru, rt = 0.13, 0.002, 0.0015, 0.003
    rings = [g.torus(R, rw, 0.010, 96, 8), g.torus(R, rw, 0.060, 96, 8), g.torus(R, rt, 0.115, 96, 8)]
    ups = []
    ru_pos = R + rt + ru + 0.0003
    for k in range(24):
        a = 2 * math.pi * k / 24
        c = (ru_pos * math.cos(a), ru_pos * math.sin(a))
        ups.append(g.cylinder((c[0], c[1], 0.004), (c[0], c[1], 0.118), ru, 8))
    grid = []
    lim = R - rw * 1.02 - 0.001
    for k in range(-5, 6):
        y = k * 0.022
        half = math.sqrt(lim ** 2 - (abs(y) + ru) ** 2) - ru
        grid.append(g.cylinder((-half, y, 0.010), (half, y, 0.010), ru, 8))
        half2 = math.sqrt(lim ** 2 - (abs(y) + ru) ** 2) - ru
        grid.append(g.cylinder((y, -half2, 0.010 + 2 * ru + 0.0002), (y, half2, 0.010 + 2 * ru + 0.0002), ru, 8))
    z_floor = 0.010 + 3 * ru + 0.0002
    cavity = g.revolve([(0.0, z_floor), (R - rw, z_floor), (R - rw, 0.115 - rt), (0.0, 0.115 - rt)], 96)
    chrome = {"shader": "metal", "color": [0.9, 0.9, 0.92], "roughness": 0.12}
    return {"id": "pugs_wirebasket_0009", "description": "a round chrome wire basket",
            "parts": [part("rings", "steel_carbon", chrome, g.merge(rings)),
                      part("uprights", "steel_carbon", chrome, g.merge(ups)),
                      part("base grid", "steel_carbon", chrome, g.merge(grid))],
            "cavities": [{"name": "basket interior, floor to top ring", "mesh": cavity}]}


def chair(boolean):
    """Oak dining chair: seat, four legs with aprons and stretchers, slatted backrest."""
    sw, sd, zs0, zs1, L = 0.42, 0.40, 0.43, 0.45, 0.035
    seat = g.box((-sw / 2, -sd / 2, zs0), (sw / 2, sd / 2, zs1))
    frame = []
    xs = (-sw / 2 + 0.01, sw / 2 - 0.01 - L)
    ys = (-sd / 2 + 0.01, sd / 2 - 0.01 - L)
    for x0 in xs:
        for y0 in ys:
            frame.append(g.box((x0, y0, 0.0), (x0 + L, y0 + L, zs0)))
    for x0 in xs:  # side aprons and stretchers (along y, between front and back legs)
        frame.append(g.box((x0 + 0.01, ys[0] + L, zs0 - 0.07), (x0 + 0.03, ys[1], zs0)))
        frame.append(g.box((x0 + 0.008, ys[0] + L, 0.14), (x0 + 0.027, ys[1], 0.165)))
    for y0 in ys:  # front/back aprons (along x)
        frame.append(g.box((xs[0] + L, y0 + 0.01, zs0 - 0.07), (xs[1], y0 + 0.03, zs0)))
    back = []
    yb = ys[1]
    for x0 in xs:
        back.append(g.box((x0, yb, zs1), (x0 + L, yb + L, 0.92)))
    back.append(g.box((xs[0] + L, yb + 0.008, 0.84), (xs[1], yb + 0.028, 0.90)))
    for k in range(3):
        xc = -0.06 + k * 0.06
        back.append(g.box((xc - 0.015, yb + 0.012, zs1), (xc + 0.015, yb + 0.024, 0.84)))
    oak = {"shader": "wood", "color": [0.55, 0.36, 0.20], "color2": [0.40, 0.24, 0.12], "rings": "y"}
    return {"id": "pugs_chair_0010", "description": "a wooden oak dining chair with a slatted back",
            "parts": [part("seat", "wood_oak", dict(oak, rings="x"), seat),
                      part("legs and rails", "wood_oak", dict(oak, rings="z"), g.merge(frame)),
                      part("backrest", "wood_oak", dict(oak, rings="z"), g.merge(back))],
            "cavities": []}


def lamp(boolean):
    """Table lamp: cast-iron base, brass stem and spider, cotton drum shade."""
    base = g.revolve([(0.0, 0.0), (0.088, 0.0), (0.09, 0.003), (0.09, 0.012), (0.075, 0.022),
                      (0.02, 0.026), (0.0, 0.026)], 64)
    stem = g.revolve([(0.0, 0.026), (0.008, 0.026), (0.008, 0.42), (0.0, 0.42)], 24)
    z0, z1, rb, rt, th = 0.25, 0.44, 0.14, 0.09, 0.0015
    shade = g.revolve([(rb, z0), (rt, z1), (rt - th, z1), (rb - th, z0)], 96)
    spider = []
    for k in range(3):
        a = 2 * math.pi * k / 3 + 0.3
        zr = 0.425
        r_in_shade = rb - th + (rt - rb) * (zr - z0) / (z1 - z0)
        d = np.array([math.cos(a), math.sin(a), 0.0])
        spider.append(g.cylinder(d * 0.0078 + [0, 0, zr], d * (r_in_shade - 0.0022) + [0, 0, zr], 0.0015, 8))
    return {"id": "pugs_lamp_0011",
            "description": "a table lamp with a black metal base, brass stem and cream fabric shade",
            "parts": [part("base", "cast_iron", {"shader": "painted_metal", "color": [0.03, 0.03, 0.03]}, base),
                      part("stem", "brass", {"shader": "metal", "color": [0.85, 0.62, 0.30],
                                             "roughness": 0.25, "brushed": True}, stem),
                      part("shade", "cotton_fabric", {"shader": "fabric", "color": [0.85, 0.80, 0.68]}, shade),
                      part("spider", "brass", {"shader": "metal", "color": [0.85, 0.62, 0.30],
                                               "roughness": 0.3}, g.merge(spider))],
            "cavities": []}


def cushion(boolean):
    """Square seat cushion 40 x 40 x 12 cm: polyurethane foam core inside a 1 mm cotton cover."""
    a, c, t = 0.199, 0.059, 0.001
    center = (0.0, 0.0, c + t)
    foam = g.superellipsoid(a, a, c, 0.45, 0.18, 64, 32, center)
    cover = g.superellipsoid(a + t, a + t, c + t, 0.45, 0.18, 64, 32, center) + foam.flipped()
    return {"id": "pugs_cushion_0012",
            "description": "a square blue-grey fabric seat cushion filled with foam",
            "parts": [part("cover", "cotton_fabric", {"shader": "fabric", "color": [0.35, 0.42, 0.50]}, cover),
                      part("foam core", "pu_foam", {"shader": "plastic", "color": [0.9, 0.8, 0.4],
                                                    "roughness": 0.9}, foam)],
            "cavities": []}


CATALOGUE = {
    "mug": mug, "stool": stool, "pan": pan, "bottle": bottle, "cuttingboard": cutting_board,
    "storagebox": storage_box, "pot": pot, "shelf": shelf, "wirebasket": wire_basket,
    "chair": chair, "lamp": lamp, "cushion": cushion,
}
SHIPPED = ["mug", "stool", "pan"]
