"""The furniture library: parametric models per category, sampled by name or category.

Primitive templates (:mod:`mjnav.scene.templates_primitive`) keep their convex parts exactly;
mesh templates (:mod:`mjnav.scene.templates_mesh`) are decomposed by CoACD once per template and
settings (cached on disk) and scaled per variant.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np

from mjnav.categories import CATEGORY_ID
from mjnav.scene import templates_primitive as tp
from mjnav.scene.decompose import CoacdConfig, decompose
from mjnav.scene.parts import FurnitureModel, Part, model_from_parts
from mjnav.scene.templates_mesh import MESH_TEMPLATES, MeshTemplate

PRIMITIVE_TEMPLATES: dict[str, tuple[str, Callable]] = {
    "chair/four_leg": ("chair", tp.chair_four_leg),
    "chair/armchair": ("chair", tp.chair_armchair),
    "chair/office": ("chair", tp.chair_office),
    "table/dining": ("table", tp.table_dining),
    "table/small": ("table", tp.table_small),
    "table/round": ("table", tp.table_round),
    "table/coffee": ("table", tp.table_coffee),
    "table/desk": ("table", tp.table_desk),
    "sofa/straight": ("sofa", tp.sofa_straight),
    "sofa/sectional": ("sofa", tp.sofa_sectional),
    "bed/double": ("bed", tp.bed_double),
    "bed/single": ("bed", tp.bed_single),
    "cabinet/wardrobe": ("cabinet", tp.cabinet_wardrobe),
    "cabinet/sideboard": ("cabinet", tp.cabinet_sideboard),
    "cabinet/tv_stand": ("cabinet", tp.cabinet_tv_stand),
    "cabinet/small": ("cabinet", tp.cabinet_small),
    "cabinet/wall": ("cabinet", tp.cabinet_wall),
    "chest_of_drawers/dresser": ("chest_of_drawers", tp.chest_dresser),
    "chest_of_drawers/nightstand": ("chest_of_drawers", tp.chest_nightstand),
    "cushion/upright": ("cushion", tp.cushion_upright),
    "cushion/pillow": ("cushion", tp.cushion_pillow),
    "plant/potted": ("plant", tp.plant_potted),
    "plant/tall": ("plant", tp.plant_tall),
    "toilet/round": ("toilet", tp.toilet_round),
    "toilet/square": ("toilet", tp.toilet_square),
    "tv_monitor/tv": ("tv_monitor", tp.tv_on_stand),
    "tv_monitor/desk": ("tv_monitor", tp.tv_monitor_desk),
    "shower/corner": ("shower", tp.shower_corner),
    "counter/straight": ("counter", tp.counter_straight),
    "counter/island": ("counter", tp.counter_island),
    "appliances/fridge": ("appliances", tp.appliance_fridge),
    "appliances/stove": ("appliances", tp.appliance_stove),
    "appliances/washer": ("appliances", tp.appliance_washer),
    "appliances/microwave": ("appliances", tp.appliance_microwave),
    "picture/framed": ("picture", tp.picture_framed),
    "stool/round": ("stool", tp.stool_round),
    "stool/ottoman": ("stool", tp.stool_ottoman),
    "towel/hanging": ("towel", tp.towel_hanging),
    "fireplace/surround": ("fireplace", tp.fireplace_surround),
    "gym_equipment/treadmill": ("gym_equipment", tp.gym_treadmill),
    "gym_equipment/bike": ("gym_equipment", tp.gym_bike),
    "seating/bench": ("seating", tp.seating_bench),
    "clothes/pile": ("clothes", tp.clothes_pile),
    "clothes/coat_stand": ("clothes", tp.clothes_coat_stand),
    "other/floor_lamp": ("other", tp.other_floor_lamp),
    "other/bookshelf": ("other", tp.other_bookshelf),
}
MESH_TEMPLATE_BY_NAME: dict[str, MeshTemplate] = {t.name: t for t in MESH_TEMPLATES}
TEMPLATE_NAMES: tuple[str, ...] = tuple(PRIMITIVE_TEMPLATES) + tuple(MESH_TEMPLATE_BY_NAME)


class FurnitureLibrary:
    """Samples furniture models. Mesh templates are decomposed lazily, once per library."""

    def __init__(self, coacd: CoacdConfig | None = None):
        self.coacd = coacd or CoacdConfig()
        self._decomposed: dict[str, tuple[object, list[np.ndarray]]] = {}
        self.decompositions = 0  # how many templates this library decomposed (or read from cache)

    def templates(self, category: str) -> list[str]:
        """Template names of a category."""
        if category not in CATEGORY_ID:
            raise KeyError(f"unknown category '{category}'")
        return [n for n in TEMPLATE_NAMES if n.split("/")[0] == category]

    def sample(self, template: str, rng: np.random.Generator) -> FurnitureModel:
        """A new variant of ``template`` (e.g. ``"bed/double"``) drawn with ``rng``."""
        if template in PRIMITIVE_TEMPLATES:
            category, build = PRIMITIVE_TEMPLATES[template]
            return model_from_parts(category, template, build(rng))
        if template in MESH_TEMPLATE_BY_NAME:
            return self._sample_mesh(MESH_TEMPLATE_BY_NAME[template], rng)
        raise KeyError(
            f"unknown furniture template '{template}'; known: {', '.join(TEMPLATE_NAMES)}"
        )

    def _sample_mesh(self, template: MeshTemplate, rng: np.random.Generator) -> FurnitureModel:
        mesh, hulls = self._reference(template)
        size = rng.uniform(template.size_lo, template.size_hi)
        scale = size / mesh.extents
        material = template.materials[int(rng.integers(len(template.materials)))]
        visual = mesh.copy()
        visual.apply_scale(scale)
        parts = [Part("mesh", np.zeros(3), np.zeros(3), h * scale) for h in hulls]
        return FurnitureModel(
            template.category,
            template.name,
            {material: visual},
            parts,
            decomposed=True,
            info={"scale": scale.tolist()},
        )

    def _reference(self, template: MeshTemplate):
        if template.name not in self._decomposed:
            mesh = _reference_mesh(template.name)
            self._decomposed[template.name] = (mesh, decompose(mesh, self.coacd, template.name))
            self.decompositions += 1
        return self._decomposed[template.name]


@cache
def _reference_mesh(name: str):
    """The reference mesh of a mesh template, centred on its footprint with its floor at z = 0."""
    mesh = MESH_TEMPLATE_BY_NAME[name].build()
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh
