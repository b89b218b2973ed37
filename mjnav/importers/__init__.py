"""Importers: the house datasets and files researchers hold, as mjnav scene bundles.

One module per input format, each with ``MODE``, ``detect`` and ``convert`` (the converter,
:mod:`mjnav.importers.convert`, asks them in turn), over a shared core:

* :mod:`~mjnav.importers.mesh` — one mesh (OBJ, GLB/glTF, STL, PLY) → one object on a floor;
* :mod:`~mjnav.importers.gltf` — a glTF/GLB scene → one object per node;
* :mod:`~mjnav.importers.mjcf` — a MuJoCo model → one object per top-level body;
* :mod:`~mjnav.importers.room` — a room scan → navigable ``structure``;
* :mod:`~mjnav.importers.procthor` — a ProcTHOR house JSON → rooms, walls with doorways,
  furniture from mjnav's library fitted to the assets' boxes;
* :mod:`~mjnav.importers.habitat` — a Habitat scene dataset / scene instance → the stage as the
  room, every object instance from its template, placed as the instance file says.

The core: :mod:`~mjnav.importers.mesh_io` (reading meshes, frames, units),
:mod:`~mjnav.importers.core` (collision parts, checks, writing the bundle), over the scene
package's decomposition (:mod:`mjnav.scene.decompose`) and bundle format
(:mod:`mjnav.scene.bundle`).
"""
