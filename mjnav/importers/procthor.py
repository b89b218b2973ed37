"""ProcTHOR house files → scene bundles (``tools/convert.py input=house.json asset_db=…``).

A ProcTHOR house (AI2's procedural houses, the JSON every THOR-based project reads; schema:
``procthor/utils/types.py`` of allenai/procthor) lists rooms (``floorPolygon``, ``roomType``),
walls (vertical rectangles, one per side of a boundary), doors and windows (``holePolygon`` on
the walls they name) and objects (``assetId``, ``position``, ``rotation``, ``children``). The
asset database (``procthor/databases/asset-database.json``: per object type, its assets with
their ``boundingBox``) gives each asset's object type and size.

**Frames.** THOR is Y-up and left-handed: mjnav's (x, y, z) is THOR's (x, z, y), and a rotation
of θ degrees about THOR's up axis is a yaw of −θ (THOR turns +z towards +x). An object's
``position`` is its bounding box's centre.

**What is approximated.** THOR's meshes are not distributed with the houses: each object is a
furniture template of its category (``mjnav.scene.furniture``) scaled to the asset's bounding
box, or a box where no template fits; walls are ``WALL_THICKNESS_M`` thick, centred on the
house's wall planes, with the doors' and windows' holes cut out (objects standing flush against
a wall plane move out of the wall's half thickness, at most 9 cm); every door is an open doorway;
``empty`` walls (rooms open to each other) are no walls.
Children (objects on receptacles) are left out unless ``children=True``.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from pathlib import Path

import numpy as np
from shapely.geometry import Point, Polygon

from mjnav.categories import CATEGORY_ID
from mjnav.errors import ConfigError
from mjnav.importers.core import check_output, load_mapping, read_json_input
from mjnav.scene.bundle import BundleConfig, SceneDescription, write_bundle
from mjnav.scene.furniture import FurnitureLibrary
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import FurnitureModel, Part, box, model_from_parts

WALL_THICKNESS_M = 0.15  # as the generated houses: every wall covers a 0.1 m map cell centre
FENCE_MARGIN_M = 0.5

# THOR object types → mjnav's categories (``categories=`` overrides or extends it); a type not
# listed becomes ``other`` and is reported
THOR_CATEGORIES: dict[str, str] = {
    "Chair": "chair",
    "ArmChair": "chair",
    "DiningTable": "table",
    "CoffeeTable": "table",
    "SideTable": "table",
    "Desk": "table",
    "Sofa": "sofa",
    "Bed": "bed",
    "Pillow": "cushion",
    "HousePlant": "plant",
    "Sink": "sink",
    "SinkBasin": "sink",
    "Toilet": "toilet",
    "Television": "tv_monitor",
    "ShowerDoor": "shower",
    "ShowerCurtain": "shower",
    "ShowerHead": "shower",
    "Bathtub": "bathtub",
    "BathtubBasin": "bathtub",
    "CounterTop": "counter",
    "Fridge": "appliances",
    "Microwave": "appliances",
    "Toaster": "appliances",
    "CoffeeMachine": "appliances",
    "StoveBurner": "appliances",
    "Stove": "appliances",
    "Painting": "picture",
    "Cabinet": "cabinet",
    "TVStand": "cabinet",
    "Dresser": "chest_of_drawers",
    "Drawer": "chest_of_drawers",
    "Stool": "stool",
    "Ottoman": "stool",
    "Footstool": "stool",
    "WashingMachine": "appliances",
    "ClothesDryer": "appliances",
    "Towel": "towel",
    "HandTowel": "towel",
    "TowelHolder": "towel",
    "Fireplace": "fireplace",
    "DogBed": "seating",
    "Bench": "seating",
    "LaundryHamper": "clothes",
    "Cloth": "clothes",
}

ROOM_TYPES = {
    "LivingRoom": "living_room",
    "Kitchen": "kitchen",
    "Bedroom": "bedroom",
    "Bathroom": "bathroom",
}


def _xz(v: dict) -> tuple[float, float]:
    """A THOR point's mjnav (x, y): THOR's (x, z)."""
    return float(v["x"]), float(v["z"])


def mjnav_yaw(thor_degrees: float) -> float:
    """The mjnav yaw (rad) of a THOR rotation about its up axis (degrees): the sign turns."""
    return -math.radians(float(thor_degrees))


def is_procthor_house(data) -> bool:
    """Whether parsed JSON looks like a ProcTHOR house."""
    return (
        isinstance(data, dict)
        and isinstance(data.get("rooms"), list)
        and isinstance(data.get("walls"), list)
        and all(isinstance(r, dict) and "floorPolygon" in r for r in data["rooms"])
    )


def load_asset_db(path: str | Path) -> dict[str, dict]:
    """asset id → {"objectType", "size" (mjnav x, y, z extents, m)} from AI2's asset database
    (object type → list of assets with ``assetId``, ``objectType``, ``boundingBox``) or a flat
    list of such assets."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"asset_db={path}: file not found; give AI2's procthor/databases/asset-database.json "
            "(allenai/procthor on GitHub) or a list of assets with assetId, objectType, boundingBox"
        )
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"asset_db={path} is not valid JSON ({e})") from None
    assets = [a for v in data.values() for a in v] if isinstance(data, dict) else data
    out = {}
    for k, a in enumerate(assets if isinstance(assets, list) else []):
        try:
            bb = a["boundingBox"]
            # THOR's bounding box: x, y (up), z; mjnav's extents: x, z, y
            size = np.array([bb["x"], bb["z"], bb["y"]], float)
            out[a["assetId"]] = {"objectType": a["objectType"], "size": size}
        except (KeyError, TypeError):
            raise ConfigError(
                f"asset_db={path}: asset {k} lacks assetId, objectType or boundingBox {{x, y, z}}"
            ) from None
    if not out:
        raise ConfigError(f"asset_db={path} holds no assets")
    return out


def _rect_floors(polygon: Polygon) -> list[tuple[float, float, float, float]]:
    """Rectangles covering a room's floor polygon: exact for rectilinear rooms (ProcTHOR's), in
    strips between the polygon's x coordinates (sampled at each strip's middle)."""
    xs = sorted({round(x, 6) for x, _ in polygon.exterior.coords})
    ys = sorted({round(y, 6) for _, y in polygon.exterior.coords})
    out = []
    for x0, x1 in zip(xs[:-1], xs[1:], strict=True):
        mid = (x0 + x1) / 2
        for y0, y1 in zip(ys[:-1], ys[1:], strict=True):
            if polygon.contains(Point(mid, (y0 + y1) / 2)):
                out.append((x0, y0, x1, y1))
    return out


def _rooms(house: dict, src: str) -> tuple[list[dict], list[tuple], dict[str, int]]:
    rooms, floors, ids = [], [], {}
    for k, r in enumerate(house["rooms"]):
        pts = [_xz(v) for v in r["floorPolygon"]]
        poly = Polygon(pts)
        if len(pts) < 3 or not poly.is_valid or poly.area <= 0:
            raise ConfigError(f"{src}: rooms[{k}] ({r.get('id')}): floorPolygon is not a polygon")
        ids[r["id"]] = k
        x0, y0, x1, y1 = poly.bounds
        rooms.append(
            {
                "id": k,
                "type": ROOM_TYPES.get(r.get("roomType"), str(r.get("roomType", "room")).lower()),
                "polygon": [list(p) for p in pts],
                "rect": [x0, y0, x1, y1],
                "source_id": r["id"],
            }
        )
        floors += _rect_floors(poly)
    return rooms, floors, ids


def _wall_key(w: dict) -> tuple:
    """A wall plane's segment, independent of which side (room) listed it."""
    xs = [_xz(v) for v in w["polygon"]]
    ends = sorted({(round(x, 4), round(y, 4)) for x, y in xs})
    return (ends[0], ends[-1])


def _wall_line(w: dict) -> tuple[np.ndarray, np.ndarray, float]:
    """A wall's first point (mjnav x, y), its unit direction and its length: THOR's wall
    polygons list the bottom edge's two ends (in either order) and the top edge's."""
    first = np.array(_xz(w["polygon"][0]))
    ends = [np.array(_xz(v)) for v in w["polygon"]]
    other = max(ends, key=lambda e: float(np.linalg.norm(e - first)))
    length = float(np.linalg.norm(other - first))
    return first, (other - first) / max(length, 1e-9), length


def _holes(house: dict, by_id: dict, src: str) -> list[tuple]:
    """Every door's and window's hole as (id, world start, world end (x, y), y0, y1, is door,
    wall id): THOR's holePolygon is x along its ``wall0`` from the wall's first point, y up."""
    out = []
    for kind in ("doors", "windows"):
        for k, d in enumerate(house.get(kind, [])):
            name = d.get("id", f"{kind}[{k}]")
            wall = d.get("wall0")
            if wall not in by_id:
                raise ConfigError(
                    f"{src}: {kind}[{k}] ({name}): wall0 {wall!r} is not one of the house's walls"
                )
            try:
                a, b = d["holePolygon"][:2]
                x0, x1 = sorted((float(a["x"]), float(b["x"])))
                y0, y1 = sorted((float(a["y"]), float(b["y"])))
            except (KeyError, ValueError, TypeError):
                raise ConfigError(
                    f"{src}: {kind}[{k}] ({name}): holePolygon needs two points {{x, y}}"
                ) from None
            first, axis, length = _wall_line(by_id[wall])
            if x0 < -0.05 or x1 > length + 0.05 or y0 < -0.05:
                raise ConfigError(
                    f"{src}: {kind}[{k}] ({name}): holePolygon x {x0:.2f}–{x1:.2f} m lies "
                    f"outside its wall {wall} ({length:.2f} m long)"
                )
            x0, x1 = max(x0, 0.0), min(x1, length)
            out.append((name, first + axis * x0, first + axis * x1, y0, y1, kind == "doors", wall))
    return out


def _wall_parts(house: dict, src: str) -> tuple[list[Part], list[dict]]:
    """The walls as boxes with their holes cut out, and the doors' openings (manifest). The
    two sides of a boundary (one wall entry per room) are one wall here."""
    by_id = {w["id"]: w for w in house["walls"]}
    holes = _holes(house, by_id, src)
    wall_of = {w_id: _wall_key(w) for w_id, w in by_id.items()}
    segments: dict[tuple, dict] = {}
    sides: dict[tuple, list[dict]] = {}
    for w in house["walls"]:
        segments.setdefault(_wall_key(w), w)
        sides.setdefault(_wall_key(w), []).append(w)
    # an open connection between two rooms: ProcTHOR's "empty" walls (no wall in THOR either)
    for key, ws in sides.items():
        if all(w.get("empty") for w in ws):
            del segments[key]
    parts, doors = [], []
    for key, w in segments.items():
        first, axis, length = _wall_line(w)
        if length < 1e-6:
            continue
        height = max(float(v["y"]) for v in w["polygon"])
        cuts = []
        normal = np.array([-axis[1], axis[0]])
        for name, p, q, y0, y1, is_door, wall in holes:
            # the hole cuts every wall on its line that it overlaps: both sides of a boundary,
            # and a longer wall of the next room running past it
            if abs((p - first) @ normal) > 0.02 or abs((q - first) @ normal) > 0.02:
                continue
            a, b = sorted((float((p - first) @ axis), float((q - first) @ axis)))
            a, b = max(a, 0.0), min(b, length)
            if b - a < 1e-3:
                continue
            cuts.append((a, b, y0, y1))
            if is_door and wall_of[wall] == key:
                centre = (p + q) / 2
                doors.append(
                    {
                        "id": name,
                        "position": [float(centre[0]), float(centre[1])],
                        "axis": "x" if abs(axis[0]) >= abs(axis[1]) else "y",
                        "width_m": float(b - a),
                    }
                )
        parts += _cut_wall(first, axis, length, height, cuts)
    return parts, doors


def _cut_wall(first, axis, length, height, cuts) -> list[Part]:
    """A wall of ``length`` × ``height`` along ``axis`` from ``first``, minus the rectangular
    ``cuts`` (x0, x1, y0, y1 along and up the wall): boxes between the cuts' edges."""
    xs = sorted({0.0, length, *(c for x0, x1, *_ in cuts for c in (x0, x1))})
    normal = np.array([-axis[1], axis[0]])
    parts = []
    for a, b in zip(xs[:-1], xs[1:], strict=True):
        if b - a < 1e-4:
            continue
        mid = (a + b) / 2
        gaps = sorted((y0, y1) for x0, x1, y0, y1 in cuts if x0 <= mid <= x1)
        z = 0.0
        spans = []
        for y0, y1 in gaps:
            if y0 > z:
                spans.append((z, y0))
            z = max(z, y1)
        if z < height:
            spans.append((z, height))
        for z0, z1 in spans:
            if z1 - z0 < 1e-4:
                continue
            p, q = first + axis * a, first + axis * b
            corners = [
                (*(c + s * normal * WALL_THICKNESS_M / 2), zz)
                for c in (p, q)
                for s in (-1, 1)
                for zz in (z0, z1)
            ]
            v = np.array(corners, float)
            lo, hi = v.min(0), v.max(0)
            if abs(axis[0]) < 1e-9 or abs(axis[1]) < 1e-9:  # axis-aligned: a box primitive
                parts.append(box(*(lo[:2] + hi[:2]) / 2, lo[2], *(hi - lo)))
            else:
                parts.append(Part("mesh", np.zeros(3), np.zeros(3), v))
    return parts


def _fit(model: FurnitureModel, size: np.ndarray) -> FurnitureModel:
    """``model`` scaled to the extents ``size`` (x, y, z) and recentred: its footprint's
    centre at x = y = 0, its bottom at z = 0."""
    lo, hi = model.bounds
    scale = np.asarray(size, float) / np.maximum(hi - lo, 1e-6)
    shift = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]) * scale
    parts = []
    for p in model.parts:
        q = p.scaled(scale)
        if q.kind == "mesh":
            q = Part("mesh", q.size, q.pos + shift, q.vertices + shift)
        else:
            q = Part(q.kind, q.size, q.pos + shift)
        parts.append(q)
    visuals = {}
    for m, mesh in model.visuals.items():
        v = mesh.copy()
        v.apply_scale(scale)
        v.apply_translation(shift)
        visuals[m] = v
    info = {**model.info, "fitted_to": [float(s) for s in size]}
    return FurnitureModel(model.category, model.template, visuals, parts, model.decomposed, info)


def _object_model(category: str, size: np.ndarray, library, rng) -> FurnitureModel:
    """A template of ``category`` scaled to ``size``; a box where the category has none."""
    templates = library.templates(category) if category in CATEGORY_ID else []
    if templates:
        model = library.sample(templates[int(rng.integers(len(templates)))], rng)
        return _fit(model, size)
    return model_from_parts(category, f"{category}/box", {"default": [box(0, 0, 0, *size)]})


def import_procthor(
    path: str | Path,
    output: str | Path,
    asset_db: str | Path,
    mapping: dict[str, str] | None = None,
    children: bool = False,
    bundle_cfg: BundleConfig | None = None,
    library: FurnitureLibrary | None = None,
    seed: int = 0,
) -> Path:
    """A ProcTHOR house file → the bundle ``output`` (see the module docstring). ``mapping``:
    THOR object type → category, over :data:`THOR_CATEGORIES`."""
    path = Path(path)
    house = _read_house(path)
    db = load_asset_db(asset_db)
    table = {**THOR_CATEGORIES, **(mapping or {})}
    bad = sorted({c for c in table.values() if c not in CATEGORY_ID})
    if bad:
        raise ConfigError(f"categories: {', '.join(bad)} are not mjnav categories")
    rooms, floors, room_ids = _rooms(house, str(path))
    walls, doors = _wall_parts(house, str(path))
    objects = _structure(walls, floors)
    unmapped = _furnish(house, objects, db, table, rooms, walls, children, library, seed, path)
    if unmapped:
        warnings.warn(
            f"{path.name}: object types with no mjnav category became 'other': "
            + ", ".join(f"{t} ×{n}" for t, n in sorted(unmapped.items()))
            + "; pass categories=<json {objectType: category}> to name them",
            stacklevel=2,
        )
    for d in doors:
        d["rooms"] = _door_rooms(rooms, d)
    source = {
        "converter": "mjnav.importers.procthor",
        "mode": "procthor",
        "input": path.name,
        "input_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "asset_db_sha256": hashlib.sha256(Path(asset_db).read_bytes()).hexdigest(),
        "children": children,
        "unmapped_types": unmapped,
        "frames": "mjnav (x, y, z) = THOR (x, z, y); yaw = -THOR rotation.y",
    }
    bounds = _fence_bounds(rooms)
    scene = SceneDescription(
        path.stem, objects, rooms, doors, bounds, source, fence=bounds, floors=floors
    )
    return write_bundle(scene, output, bundle_cfg or BundleConfig(min_navigable_m2=1.0))


def _fence_bounds(rooms: list[dict]) -> tuple[float, float, float, float]:
    """The house's fence: the rooms' bounding rectangle and FENCE_MARGIN_M around it."""
    x0 = min(r["rect"][0] for r in rooms) - FENCE_MARGIN_M
    y0 = min(r["rect"][1] for r in rooms) - FENCE_MARGIN_M
    x1 = max(r["rect"][2] for r in rooms) + FENCE_MARGIN_M
    y1 = max(r["rect"][3] for r in rooms) + FENCE_MARGIN_M
    return (x0, y0, x1, y1)


def _read_house(path: Path) -> dict:
    try:
        house = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: not a readable JSON file ({e})") from None
    if not is_procthor_house(house):
        raise ConfigError(
            f"{path}: not a ProcTHOR house (it needs rooms with floorPolygon and walls); "
            "for a mesh or a glTF scene give the file itself, for Habitat its scene_dataset_config"
        )
    return house


def _structure(walls: list[Part], floors: list[tuple]) -> list[SceneObject]:
    """The house's walls (one ``structure`` object) and floors (one ``free-space`` object)."""
    floor_parts = [
        box((x0 + x1) / 2, (y0 + y1) / 2, -0.1, x1 - x0, y1 - y0, 0.1) for x0, y0, x1, y1 in floors
    ]
    return [
        SceneObject(
            1,
            "structure",
            model_from_parts("structure", "structure/walls", {"wall": walls}),
            np.zeros(3),
            info={"kind": "walls"},
        ),
        SceneObject(
            2,
            "free-space",
            model_from_parts("free-space", "structure/floor", {"floor": floor_parts}),
            np.zeros(3),
            info={"kind": "floor"},
        ),
    ]


def _furnish(house, objects, db, table, rooms, walls, children, library, seed, path) -> dict:
    """The house's objects (and with ``children`` the objects on them) appended to
    ``objects``: mjnav's furniture fitted to each asset's box at its position and yaw; returns
    the object types no category was found for, with their counts."""
    library = library or FurnitureLibrary()
    rng = np.random.default_rng(seed)
    unmapped: dict[str, int] = {}
    todo = [(o, None) for o in house.get("objects", [])]
    while todo:
        o, parent = todo.pop(0)
        if o.get("assetId") not in db:
            raise ConfigError(
                f"{path}: object {o.get('id')}: assetId {o.get('assetId')!r} is not in the asset "
                "database; give the asset_db these houses were made with"
            )
        asset = db[o["assetId"]]
        category = table.get(asset["objectType"])
        if category is None:
            unmapped[asset["objectType"]] = unmapped.get(asset["objectType"], 0) + 1
            category = "other"
        size = asset["size"]
        cx, cy = _xz(o["position"])
        bottom = float(o["position"]["y"]) - size[2] / 2
        yaw = mjnav_yaw(o.get("rotation", {}).get("y", 0.0))
        if parent is None:  # (children stand on their receptacles, not by walls)
            cx, cy = _off_walls(cx, cy, size, yaw, walls, bottom)
        info = {
            "source_id": o.get("id"),
            "assetId": o["assetId"],
            "objectType": asset["objectType"],
        }
        objects.append(
            SceneObject(
                len(objects) + 1,
                category,
                _object_model(category, size, library, rng),
                np.array([cx, cy, bottom]),
                yaw,
                room_id=_room_of(rooms, cx, cy),
                info=info | ({"parent": parent} if parent else {}),
            )
        )
        if children:
            todo += [(c, o.get("id")) for c in o.get("children", [])]
    return unmapped


MAX_WALL_SHIFT_M = 0.09


def _off_walls(
    cx: float, cy: float, size: np.ndarray, yaw: float, walls: list[Part], bottom: float
) -> tuple[float, float]:
    """The footprint centre moved out of the walls it overlaps: THOR's objects stand flush
    against zero-thickness wall planes, so half a wall's thickness of them would lie inside
    mjnav's walls — and a target's cells inside a wall are seen, and approached, from the
    room behind it. Each overlap is undone along the wall's thin axis, at most
    ``MAX_WALL_SHIFT_M`` in all (an object that far into a wall is left where it is)."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    half = np.array([c * size[0] + s * size[1], s * size[0] + c * size[1]]) / 2
    x, y = cx, cy
    for _ in range(3):
        moved = False
        for w in walls:
            if w.kind != "box" or bottom >= w.pos[2] + w.size[2] / 2:
                continue  # (a mesh part: a slanted wall, left alone; or a wall below the object)
            lo, hi = w.pos[:2] - w.size[:2] / 2, w.pos[:2] + w.size[:2] / 2
            over = np.minimum([x, y] + half, hi) - np.maximum([x, y] - half, lo)
            if (over <= 1e-4).any():
                continue
            axis = int(np.argmin(w.size[:2]))  # the wall's thin axis
            sign = 1.0 if [x, y][axis] >= w.pos[axis] else -1.0
            step = sign * (over[axis] + 0.005)
            if axis == 0:
                x += step
            else:
                y += step
            moved = True
        if not moved:
            break
    if math.hypot(x - cx, y - cy) > MAX_WALL_SHIFT_M:
        return cx, cy
    return x, y


def _room_of(rooms: list[dict], x: float, y: float) -> int | None:
    for r in rooms:
        if Polygon(r["polygon"]).buffer(0.05).contains(Point(x, y)):
            return r["id"]
    return None


def _door_rooms(rooms: list[dict], door: dict) -> list[int]:
    """The rooms on either side of a door (its centre offset across its wall)."""
    x, y = door["position"]
    out = []
    for dx, dy in ((0.3, 0), (-0.3, 0), (0, 0.3), (0, -0.3)):
        r = _room_of(rooms, x + dx, y + dy)
        if r is not None and r not in out:
            out.append(r)
    return out


def check_conversion(house_path: str | Path, bundle_dir: str | Path) -> dict:
    """How a converted house matches its file: each top-level object's bounding-box centre
    (x, y) against the file's ``position`` (the share within 10 cm, the largest distance), and
    whether the navigable cells of every room lie in one connected region (every room
    reachable from every other by the bundle's agent)."""
    from scipy import ndimage
    from shapely import contains_xy

    from mjnav.scene.loader import load_bundle

    house = json.loads(Path(house_path).read_text())
    bundle = load_bundle(bundle_dir)
    placed = {
        o["info"]["source_id"]: o
        for o in bundle.objects.values()
        if "source_id" in o.get("info", {}) and "parent" not in o["info"]
    }
    errors = []
    for o in house.get("objects", []):
        m = placed.get(o["id"])
        if m is None:
            errors.append(math.inf)
            continue
        centre = (np.array(m["bbox_min"][:2]) + np.array(m["bbox_max"][:2])) / 2
        errors.append(float(np.linalg.norm(centre - _xz(o["position"]))))
    errors = np.array(errors)
    nav, spec = bundle.navigation.astype(bool), bundle.nav_spec
    labels, _ = ndimage.label(nav)
    cells = np.argwhere(nav)
    xy = spec.to_world(cells)
    regions = []
    for r in bundle.manifest["rooms"]:
        inside = contains_xy(Polygon(r["polygon"]), xy[:, 0], xy[:, 1])
        if not inside.any():
            regions.append(None)
            continue
        ids, counts = np.unique(labels[tuple(cells[inside].T)], return_counts=True)
        regions.append(int(ids[np.argmax(counts)]))
    return {
        "objects": len(errors),
        "placed_within_10cm": float((errors <= 0.10).mean()) if len(errors) else 1.0,
        "max_placement_error_m": float(errors.max()) if len(errors) else 0.0,
        "rooms": len(regions),
        "rooms_connected": None not in regions and len(set(regions)) <= 1,
        "navigable_m2": float(nav.sum() * spec.cell_m**2),
    }


MODE = "procthor"


def detect(path: Path, cfg) -> bool:
    """A JSON file holding a ProcTHOR house (read from its content)."""
    return path.suffix.lower() == ".json" and is_procthor_house(read_json_input(path))


def convert(cfg, bundle_cfg: BundleConfig) -> Path:
    check_output(cfg.output, bundle_cfg)
    if not cfg.asset_db:
        raise ConfigError(
            f"{cfg.input} is a ProcTHOR house: give asset_db=<asset-database.json> "
            "(procthor/databases/ of allenai/procthor), for each asset's type and size"
        )
    return import_procthor(
        cfg.input,
        cfg.output,
        cfg.asset_db,
        load_mapping(cfg.categories),
        children=cfg.children,
        bundle_cfg=bundle_cfg,
    )
