"""Parametric furniture built from convex primitives: its collision parts are exact.

Each builder takes a random generator and returns ``{material: [Part, ...]}`` in the object frame
(see :mod:`mjnav.scene.parts`: back at -y, front towards +y, floor at z = 0). Dimensions are drawn
from realistic ranges, so every call gives another variant.
"""

from __future__ import annotations

import numpy as np

from mjnav.scene.materials import ARTS, FABRICS, WOODS
from mjnav.scene.parts import Part, box, cylinder, ellipsoid

Parts = dict[str, list[Part]]


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    return options[int(rng.integers(len(options)))]


def _legs(w: float, d: float, h: float, t: float, inset: float = 0.0) -> list[Part]:
    """Four square legs of side t and height h under a w × d top."""
    xs, ys = (w / 2 - t / 2 - inset), (d / 2 - t / 2 - inset)
    return [box(sx * xs, sy * ys, 0.0, t, t, h) for sx in (-1, 1) for sy in (-1, 1)]


def _merge(*groups: tuple[str, list[Part]]) -> Parts:
    out: Parts = {}
    for material, parts in groups:
        out.setdefault(material, []).extend(parts)
    return out


# chair ------------------------------------------------------------------------------------------
def chair_four_leg(rng: np.random.Generator) -> Parts:
    w, d = _u(rng, 0.42, 0.52), _u(rng, 0.44, 0.54)
    seat_h, top_h, t = _u(rng, 0.43, 0.48), _u(rng, 0.82, 1.0), _u(rng, 0.035, 0.05)
    wood, seat = _pick(rng, WOODS), _pick(rng, FABRICS + WOODS)
    frame = _legs(w, d, seat_h - 0.04, t)
    frame += [
        box(sx * (w / 2 - t / 2), -d / 2 + t / 2, seat_h, t, t, top_h - seat_h) for sx in (-1, 1)
    ]
    frame.append(box(0, -d / 2 + 0.015, seat_h + 0.18, w - 2 * t, 0.03, top_h - seat_h - 0.2))
    return _merge((wood, frame), (seat, [box(0, 0, seat_h - 0.04, w, d, 0.04)]))


def chair_armchair(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 0.7, 0.9), _u(rng, 0.72, 0.88), _u(rng, 0.78, 0.95)
    seat_h, arm_w, back_t = _u(rng, 0.40, 0.45), _u(rng, 0.1, 0.16), _u(rng, 0.14, 0.2)
    fabric = _pick(rng, FABRICS)
    body = [
        box(0, back_t / 2, 0.1, w - 2 * arm_w, d - back_t, seat_h - 0.1),
        box(0, -d / 2 + back_t / 2, 0.1, w, back_t, h - 0.1),
        box(-w / 2 + arm_w / 2, back_t / 2, 0.1, arm_w, d - back_t, 0.5),
        box(w / 2 - arm_w / 2, back_t / 2, 0.1, arm_w, d - back_t, 0.5),
    ]
    return _merge((fabric, body), ("wood_dark", _legs(w, d, 0.1, 0.05, 0.03)))


def chair_office(rng: np.random.Generator) -> Parts:
    w, d = _u(rng, 0.5, 0.6), _u(rng, 0.5, 0.6)
    seat_h, top_h = _u(rng, 0.45, 0.52), _u(rng, 0.9, 1.1)
    fabric = _pick(rng, ("fabric_charcoal", "fabric_grey", "black", "fabric_blue"))
    base = [cylinder(0, 0, 0, min(w, d) / 2, 0.06), cylinder(0, 0, 0.06, 0.03, seat_h - 0.14)]
    body = [box(0, 0.02, seat_h - 0.08, w, d - 0.04, 0.08)]
    body.append(box(0, -d / 2 + 0.04, seat_h + 0.05, w * 0.9, 0.06, top_h - seat_h - 0.05))
    return _merge(("metal_dark", base), (fabric, body))


# table ------------------------------------------------------------------------------------------
def _four_leg_table(rng: np.random.Generator, w: float, d: float, h: float) -> Parts:
    wood, t = _pick(rng, WOODS), _u(rng, 0.05, 0.08)
    top = [box(0, 0, h - 0.04, w, d, 0.04)]
    return _merge((wood, top + _legs(w, d, h - 0.04, t, 0.04)))


def table_dining(rng: np.random.Generator) -> Parts:
    w = _u(rng, 1.2, 1.9)
    return _four_leg_table(rng, w, _u(rng, 0.8, 1.0), _u(rng, 0.72, 0.78))


def table_small(rng: np.random.Generator) -> Parts:
    s = _u(rng, 0.7, 0.95)
    return _four_leg_table(rng, s, s * _u(rng, 0.8, 1.0), _u(rng, 0.72, 0.77))


def table_round(rng: np.random.Generator) -> Parts:
    r, h = _u(rng, 0.45, 0.62), _u(rng, 0.72, 0.77)
    wood = _pick(rng, WOODS)
    parts = [cylinder(0, 0, h - 0.04, r, 0.04), cylinder(0, 0, 0.03, 0.06, h - 0.07)]
    parts.append(cylinder(0, 0, 0, r * 0.55, 0.03))
    return _merge((wood, parts))


def table_coffee(rng: np.random.Generator) -> Parts:
    return _four_leg_table(rng, _u(rng, 0.9, 1.3), _u(rng, 0.5, 0.7), _u(rng, 0.38, 0.48))


def table_desk(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 1.1, 1.6), _u(rng, 0.6, 0.75), _u(rng, 0.72, 0.76)
    wood = _pick(rng, WOODS)
    panels = [box(sx * (w / 2 - 0.015), 0, 0, 0.03, d - 0.04, h - 0.03) for sx in (-1, 1)]
    drawers = [box(w / 2 - 0.23, 0, 0.15, 0.4, d - 0.06, h - 0.2)]
    return _merge((wood, [box(0, 0, h - 0.03, w, d, 0.03)] + panels), ("wood_white", drawers))


# sofa -------------------------------------------------------------------------------------------
def sofa_straight(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 1.6, 2.4), _u(rng, 0.85, 1.0), _u(rng, 0.78, 0.95)
    seat_h, arm_w, back_t = _u(rng, 0.42, 0.47), _u(rng, 0.14, 0.24), _u(rng, 0.18, 0.25)
    fabric = _pick(rng, FABRICS)
    body = [
        box(0, back_t / 2, 0.08, w - 2 * arm_w, d - back_t, seat_h - 0.08),
        box(0, -d / 2 + back_t / 2, 0.08, w, back_t, h - 0.08),
        box(-w / 2 + arm_w / 2, back_t / 2, 0.08, arm_w, d - back_t, 0.58),
        box(w / 2 - arm_w / 2, back_t / 2, 0.08, arm_w, d - back_t, 0.58),
    ]
    return _merge((fabric, body), ("wood_dark", _legs(w, d, 0.08, 0.05, 0.04)))


def sofa_sectional(rng: np.random.Generator) -> Parts:
    """An L-shaped sectional: the chaise runs forward on the +x end. A union of boxes, so exact."""
    w, d, chaise_d = _u(rng, 2.2, 2.8), _u(rng, 0.85, 0.95), _u(rng, 1.5, 1.7)
    h, seat_h, back_t, chaise_w = _u(rng, 0.8, 0.9), 0.44, 0.2, _u(rng, 0.8, 0.95)
    fabric = _pick(rng, FABRICS)
    y0 = -chaise_d / 2  # back of the sofa
    body = [
        box(0, y0 + back_t / 2, 0.06, w, back_t, h - 0.06),
        box(
            0.09 - chaise_w / 2,
            y0 + (back_t + d) / 2,
            0.06,
            w - chaise_w - 0.18,
            d - back_t,
            seat_h - 0.06,
        ),
        box(-w / 2 + 0.09, y0 + (back_t + d) / 2, 0.06, 0.18, d - back_t, 0.58),
        box(
            w / 2 - chaise_w / 2,
            (y0 + back_t + chaise_d / 2) / 2,
            0.06,
            chaise_w,
            chaise_d - back_t,
            seat_h - 0.06,
        ),
    ]
    return _merge((fabric, body))


# bed --------------------------------------------------------------------------------------------
def _bed(rng: np.random.Generator, w: float) -> Parts:
    d, frame_h, mattress_h = _u(rng, 1.95, 2.15), _u(rng, 0.25, 0.35), _u(rng, 0.18, 0.25)
    head_h, head_t = _u(rng, 0.9, 1.25), 0.06
    wood, sheets = (
        _pick(rng, WOODS),
        _pick(rng, ("linen", "fabric_beige", "fabric_blue", "fabric_grey")),
    )
    frame = [
        box(0, head_t / 2, 0, w, d - head_t, frame_h),
        box(0, -d / 2 + head_t / 2, 0, w, head_t, head_h),
    ]
    mattress = [box(0, head_t / 2 + 0.01, frame_h, w - 0.06, d - head_t - 0.06, mattress_h)]
    return _merge((wood, frame), (sheets, mattress))


def bed_double(rng: np.random.Generator) -> Parts:
    return _bed(rng, _u(rng, 1.4, 1.8))


def bed_single(rng: np.random.Generator) -> Parts:
    return _bed(rng, _u(rng, 0.9, 1.05))


# cabinets and drawers ---------------------------------------------------------------------------
def _casework(
    rng: np.random.Generator,
    w: float,
    d: float,
    h: float,
    fronts: int,
    vertical: bool,
    leg_h: float,
) -> Parts:
    """A box body on legs with ``fronts`` door or drawer fronts and a handle on each."""
    body_mat, front_mat = _pick(rng, WOODS), _pick(rng, WOODS)
    body = [box(0, -0.01, leg_h, w, d - 0.02, h - leg_h)]
    fronts_parts, handles = [], []
    gap, inner_h = 0.01, h - leg_h
    for i in range(fronts):
        if vertical:  # side-by-side doors
            fw = (w - gap * (fronts + 1)) / fronts
            cx = -w / 2 + gap + fw / 2 + i * (fw + gap)
            fronts_parts.append(box(cx, d / 2 - 0.01, leg_h + gap, fw, 0.02, inner_h - 2 * gap))
            handles.append(
                box(
                    cx + (fw / 2 - 0.05) * (1 if i % 2 == 0 else -1),
                    d / 2 + 0.01,
                    leg_h + inner_h * 0.45,
                    0.02,
                    0.02,
                    0.12,
                )
            )
        else:  # stacked drawers
            fh = (inner_h - gap * (fronts + 1)) / fronts
            z0 = leg_h + gap + i * (fh + gap)
            fronts_parts.append(box(0, d / 2 - 0.01, z0, w - 2 * gap, 0.02, fh))
            handles.append(box(0, d / 2 + 0.01, z0 + fh / 2 - 0.01, min(0.2, w / 3), 0.02, 0.02))
    legs = _legs(w, d, leg_h, 0.04, 0.02) if leg_h > 0 else []
    return _merge((body_mat, body + legs), (front_mat, fronts_parts), ("metal", handles))


def cabinet_wardrobe(rng: np.random.Generator) -> Parts:
    w = _u(rng, 0.8, 1.6)
    return _casework(
        rng, w, _u(rng, 0.55, 0.62), _u(rng, 1.9, 2.2), 2 if w < 1.2 else 3, True, 0.05
    )


def cabinet_sideboard(rng: np.random.Generator) -> Parts:
    w = _u(rng, 1.1, 1.8)
    return _casework(rng, w, _u(rng, 0.4, 0.5), _u(rng, 0.75, 0.9), 2 if w < 1.4 else 3, True, 0.12)


def cabinet_tv_stand(rng: np.random.Generator) -> Parts:
    return _casework(
        rng, _u(rng, 1.2, 1.8), _u(rng, 0.38, 0.48), _u(rng, 0.42, 0.55), 2, True, 0.06
    )


def cabinet_small(rng: np.random.Generator) -> Parts:
    return _casework(rng, _u(rng, 0.4, 0.7), _u(rng, 0.3, 0.4), _u(rng, 0.8, 1.2), 1, True, 0.04)


def cabinet_wall(rng: np.random.Generator) -> Parts:
    """Kitchen wall cabinet: its parts start at z = 0 here; placement lifts it onto the wall."""
    return _casework(rng, _u(rng, 0.6, 1.2), _u(rng, 0.32, 0.36), _u(rng, 0.6, 0.75), 2, True, 0.0)


def chest_dresser(rng: np.random.Generator) -> Parts:
    h = _u(rng, 0.75, 1.1)
    return _casework(
        rng, _u(rng, 0.8, 1.4), _u(rng, 0.45, 0.55), h, 3 if h < 0.9 else 4, False, 0.08
    )


def chest_nightstand(rng: np.random.Generator) -> Parts:
    return _casework(
        rng, _u(rng, 0.4, 0.55), _u(rng, 0.35, 0.45), _u(rng, 0.45, 0.6), 2, False, 0.06
    )


# small things -----------------------------------------------------------------------------------
def cushion_upright(rng: np.random.Generator) -> Parts:
    w, t, h = _u(rng, 0.38, 0.5), _u(rng, 0.12, 0.18), _u(rng, 0.35, 0.45)
    return _merge((_pick(rng, FABRICS), [ellipsoid(0, 0, h / 2, w / 2, t / 2, h / 2)]))


def cushion_pillow(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 0.5, 0.7), _u(rng, 0.35, 0.45), _u(rng, 0.12, 0.16)
    return _merge(
        (
            _pick(rng, ("linen", "fabric_beige", "porcelain")),
            [ellipsoid(0, 0, h / 2, w / 2, d / 2, h / 2)],
        )
    )


def plant_potted(rng: np.random.Generator) -> Parts:
    r, pot_h = _u(rng, 0.12, 0.22), _u(rng, 0.22, 0.42)
    foliage = [ellipsoid(0, 0, pot_h + r * 1.4, r * 1.6, r * 1.6, r * 1.8)]
    if rng.random() < 0.5:
        foliage.append(ellipsoid(r * 0.5, -r * 0.3, pot_h + r * 2.8, r * 1.1, r * 1.1, r * 1.3))
    pot = _pick(rng, ("terracotta", "ceramic_white", "stone_dark"))
    return _merge(
        (pot, [cylinder(0, 0, 0, r, pot_h)]), (_pick(rng, ("leaves", "leaves_dark")), foliage)
    )


def plant_tall(rng: np.random.Generator) -> Parts:
    r, pot_h, h = _u(rng, 0.15, 0.22), _u(rng, 0.3, 0.45), _u(rng, 1.3, 1.8)
    stem = [cylinder(0, 0, pot_h, 0.025, h - pot_h - 0.4)]
    crown = [ellipsoid(0, 0, h - 0.35, 0.35, 0.35, 0.35)]
    return _merge(
        ("ceramic_white", [cylinder(0, 0, 0, r, pot_h)]), ("wood_dark", stem), ("leaves", crown)
    )


def toilet_round(rng: np.random.Generator) -> Parts:
    d, tank_w = _u(rng, 0.62, 0.72), _u(rng, 0.36, 0.44)
    bowl_r = _u(rng, 0.17, 0.2)
    parts = [
        box(0, -d / 2 + 0.09, 0, tank_w, 0.18, _u(rng, 0.75, 0.85)),
        cylinder(0, -d / 2 + 0.18 + bowl_r * 0.8, 0, bowl_r * 0.7, 0.25),
        cylinder(0, -d / 2 + 0.18 + bowl_r * 0.8, 0.25, bowl_r, 0.16),
    ]
    return _merge(("porcelain", parts))


def toilet_square(rng: np.random.Generator) -> Parts:
    d, w = _u(rng, 0.6, 0.7), _u(rng, 0.36, 0.42)
    parts = [
        box(0, -d / 2 + 0.08, 0, w, 0.16, _u(rng, 0.75, 0.85)),
        box(0, 0.08, 0, w * 0.95, d - 0.16, 0.41),
    ]
    return _merge(("porcelain", parts))


def tv_on_stand(rng: np.random.Generator) -> Parts:
    w = _u(rng, 0.8, 1.4)
    h = w * 9 / 16
    parts = [box(0, 0, 0, 0.3, 0.2, 0.02), box(0, -0.04, 0.02, 0.06, 0.04, 0.08)]
    return _merge(("metal_dark", parts), ("black", [box(0, -0.04, 0.1, w, 0.05, h)]))


def tv_monitor_desk(rng: np.random.Generator) -> Parts:
    w = _u(rng, 0.5, 0.65)
    parts = [box(0, 0, 0, 0.22, 0.16, 0.015), box(0, -0.03, 0.015, 0.04, 0.03, 0.12)]
    return _merge(("metal_dark", parts), ("black", [box(0, -0.03, 0.09, w, 0.03, w * 0.58)]))


def shower_corner(rng: np.random.Generator) -> Parts:
    """A tray in a corner (walls at -y and -x), glass on the front and +x sides, a head on the wall."""
    s, h = _u(rng, 0.8, 1.0), _u(rng, 1.9, 2.05)
    tray = [box(0, 0, 0, s, s, 0.07)]
    glass = [
        box(s / 2 - 0.005, 0, 0.07, 0.01, s, h - 0.07),
        box(s * 0.2, s / 2 - 0.005, 0.07, s * 0.6, 0.01, h - 0.07),
    ]
    head = [
        box(-s / 2 + 0.15, -s / 2 + 0.04, 1.75, 0.16, 0.08, 0.05),
        box(-s / 2 + 0.15, -s / 2 + 0.01, 0.9, 0.03, 0.02, 0.85),
    ]
    return _merge(("ceramic_white", tray), ("glass", glass), ("metal", head))


def counter_straight(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 1.2, 2.6), _u(rng, 0.6, 0.65), _u(rng, 0.88, 0.92)
    base = [box(0, -0.03, 0.1, w, d - 0.06, h - 0.14), box(0, -0.08, 0, w, d - 0.16, 0.1)]
    top_mat = _pick(rng, ("stone", "stone_dark", "wood_light"))
    return _merge((_pick(rng, WOODS), base), (top_mat, [box(0, 0, h - 0.04, w, d, 0.04)]))


def counter_island(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 1.2, 2.0), _u(rng, 0.8, 1.0), _u(rng, 0.88, 0.92)
    top_mat = _pick(rng, ("stone", "stone_dark", "wood_light"))
    return _merge(
        (_pick(rng, WOODS), [box(0, 0, 0, w - 0.1, d - 0.2, h - 0.04)]),
        (top_mat, [box(0, 0, h - 0.04, w, d, 0.04)]),
    )


def appliance_fridge(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 0.6, 0.9), _u(rng, 0.65, 0.75), _u(rng, 1.7, 1.95)
    body_mat = _pick(rng, ("metal", "porcelain", "metal_dark"))
    handles = [
        box(w / 2 - 0.06, d / 2 + 0.02, h * 0.65, 0.03, 0.04, 0.3),
        box(w / 2 - 0.06, d / 2 + 0.02, h * 0.25, 0.03, 0.04, 0.25),
    ]
    return _merge((body_mat, [box(0, 0, 0, w, d, h)]), ("metal_dark", handles))


def appliance_stove(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 0.58, 0.62), 0.6, _u(rng, 0.88, 0.92)
    body = [box(0, 0, 0, w, d, h - 0.02)]
    dark = [box(0, 0, h - 0.02, w - 0.04, d - 0.04, 0.02), box(0, d / 2, 0.15, w * 0.8, 0.02, 0.45)]
    return _merge((_pick(rng, ("metal", "porcelain")), body), ("black", dark))


def appliance_washer(rng: np.random.Generator) -> Parts:
    w, d, h = 0.6, _u(rng, 0.55, 0.62), _u(rng, 0.84, 0.88)
    door = [ellipsoid(0, d / 2, h * 0.45, 0.17, 0.025, 0.17)]
    return _merge(("porcelain", [box(0, 0, 0, w, d, h)]), ("glass", door))


def appliance_microwave(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 0.45, 0.55), _u(rng, 0.32, 0.4), _u(rng, 0.26, 0.32)
    return _merge(
        (_pick(rng, ("metal", "black")), [box(0, 0, 0, w, d, h)]),
        ("black", [box(-0.05, d / 2, 0.04, w * 0.6, 0.01, h - 0.08)]),
    )


def picture_framed(rng: np.random.Generator) -> Parts:
    """A framed picture: its parts start at z = 0; placement hangs it on a wall."""
    w, h = _u(rng, 0.35, 1.2), _u(rng, 0.3, 0.85)
    frame = [box(0, -0.01, 0, w, 0.02, h)]
    canvas = [box(0, 0.005, 0.04, w - 0.08, 0.01, h - 0.08)]
    return _merge(
        (_pick(rng, ("wood_dark", "black", "wood_light")), frame), (_pick(rng, ARTS), canvas)
    )


def stool_round(rng: np.random.Generator) -> Parts:
    r, h = _u(rng, 0.15, 0.2), _u(rng, 0.45, 0.78)
    seat = [cylinder(0, 0, h - 0.05, r, 0.05)]
    legs = [
        box(sx * r * 0.55, sy * r * 0.55, 0, 0.03, 0.03, h - 0.05)
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    return _merge((_pick(rng, WOODS + FABRICS), seat), (_pick(rng, ("metal", "wood_dark")), legs))


def stool_ottoman(rng: np.random.Generator) -> Parts:
    s, h = _u(rng, 0.45, 0.7), _u(rng, 0.38, 0.45)
    return _merge(
        (_pick(rng, FABRICS), [box(0, 0, 0.04, s, s * _u(rng, 0.7, 1.0), h - 0.04)]),
        ("wood_dark", _legs(s, s * 0.7, 0.04, 0.04, 0.02)),
    )


def towel_hanging(rng: np.random.Generator) -> Parts:
    """A towel on a rail: parts start at z = 0; placement hangs it on a wall."""
    w, h = _u(rng, 0.35, 0.6), _u(rng, 0.45, 0.7)
    rail = [box(0, -0.02, h - 0.02, w + 0.1, 0.02, 0.02)]
    towel = [box(0, 0.0, 0, w, 0.03, h - 0.02)]
    return _merge(("metal", rail), (_pick(rng, ("towel_white", "towel_blue")), towel))


def fireplace_surround(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 1.2, 1.6), _u(rng, 0.3, 0.42), _u(rng, 1.0, 1.2)
    opening_w, opening_h = w * 0.55, h * 0.55
    side_w = (w - opening_w) / 2
    surround = [
        box(-w / 2 + side_w / 2, 0, 0.05, side_w, d, h - 0.1),
        box(w / 2 - side_w / 2, 0, 0.05, side_w, d, h - 0.1),
        box(0, 0, 0.05 + opening_h, opening_w, d, h - 0.15 - opening_h),
        box(0, 0.02, h - 0.05, w + 0.1, d + 0.04, 0.05),
    ]
    firebox = [box(0, -d / 2 + 0.05, 0.05, opening_w, 0.1, opening_h)]
    hearth = [box(0, 0.1, 0, w + 0.1, d + 0.2, 0.05)]
    stone = _pick(rng, ("stone", "brick", "wood_white"))
    return _merge((stone, surround), ("black", firebox), ("stone_dark", hearth))


def gym_treadmill(rng: np.random.Generator) -> Parts:
    w, d = _u(rng, 0.75, 0.9), _u(rng, 1.6, 1.9)
    deck = [box(0, 0, 0, w, d, 0.2)]
    frame = [box(sx * (w / 2 - 0.03), -d / 2 + 0.1, 0.2, 0.05, 0.06, 1.05) for sx in (-1, 1)]
    frame.append(box(0, -d / 2 + 0.12, 1.15, w, 0.25, 0.1))
    return _merge(("rubber", deck), ("metal_dark", frame))


def gym_bike(rng: np.random.Generator) -> Parts:
    d = _u(rng, 1.0, 1.2)
    parts = [
        box(0, 0, 0, 0.5, d, 0.06),
        box(0, -0.1, 0.06, 0.12, 0.5, 0.35),
        cylinder(0, 0.25, 0.06, 0.03, 0.75),
    ]
    parts += [
        box(0, 0.25, 0.81, 0.25, 0.3, 0.06),
        cylinder(0, -d / 2 + 0.15, 0.06, 0.03, 1.0),
        box(0, -d / 2 + 0.15, 1.06, 0.5, 0.06, 0.05),
    ]
    return _merge(("metal_dark", parts))


def seating_bench(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 1.0, 1.6), _u(rng, 0.35, 0.45), _u(rng, 0.42, 0.48)
    wood = _pick(rng, WOODS)
    parts = [box(0, 0, h - 0.05, w, d, 0.05)] + [
        box(sx * (w / 2 - 0.1), 0, 0, 0.05, d - 0.04, h - 0.05) for sx in (-1, 1)
    ]
    return _merge((wood, parts))


def clothes_pile(rng: np.random.Generator) -> Parts:
    w, d = _u(rng, 0.3, 0.5), _u(rng, 0.25, 0.4)
    parts = [
        ellipsoid(0, 0, 0.05, w / 2, d / 2, 0.05),
        ellipsoid(w * 0.1, -d * 0.1, 0.11, w * 0.4, d * 0.4, 0.04),
    ]
    return _merge((_pick(rng, ("clothes_mixed", "clothes_denim", "fabric_red")), parts))


def clothes_coat_stand(rng: np.random.Generator) -> Parts:
    h = _u(rng, 1.6, 1.8)
    stand = [cylinder(0, 0, 0, 0.2, 0.03), cylinder(0, 0, 0.03, 0.02, h - 0.03)]
    coats = [
        ellipsoid(0.1, 0, h - 0.45, 0.12, 0.18, 0.35),
        ellipsoid(-0.1, 0.02, h - 0.5, 0.12, 0.16, 0.32),
    ]
    return _merge(("wood_dark", stand), (_pick(rng, ("clothes_mixed", "clothes_denim")), coats))


def other_floor_lamp(rng: np.random.Generator) -> Parts:
    h, r = _u(rng, 1.4, 1.7), _u(rng, 0.16, 0.24)
    parts = [cylinder(0, 0, 0, 0.14, 0.03), cylinder(0, 0, 0.03, 0.015, h - 0.3)]
    return _merge(("metal_dark", parts), ("linen", [cylinder(0, 0, h - 0.3, r, 0.3)]))


def other_bookshelf(rng: np.random.Generator) -> Parts:
    w, d, h = _u(rng, 0.6, 1.2), _u(rng, 0.28, 0.36), _u(rng, 1.2, 2.0)
    wood = _pick(rng, WOODS)
    n = max(3, int(h / 0.38))
    parts = [box(sx * (w / 2 - 0.01), 0, 0, 0.02, d, h) for sx in (-1, 1)] + [
        box(0, -d / 2 + 0.005, 0, w, 0.01, h)
    ]
    parts += [box(0, 0, i * (h - 0.02) / n, w - 0.04, d, 0.02) for i in range(n + 1)]
    books = [
        box(0, 0.0, i * (h - 0.02) / n + 0.02, (w - 0.1) * 0.8, d * 0.7, 0.22) for i in range(n)
    ]
    return _merge((wood, parts), (_pick(rng, ARTS), books))


def door_frame(width: float, wall_thickness: float, height: float) -> Parts:
    """Jambs and head of a door opening ``width`` wide in a wall ``wall_thickness`` thick."""
    t, d = 0.05, wall_thickness + 0.02
    parts = [box(sx * (width / 2 - t / 2), 0, 0, t, d, height) for sx in (-1, 1)]
    parts.append(box(0, 0, height, width, d, 0.08))
    return {"door_frame": parts}
