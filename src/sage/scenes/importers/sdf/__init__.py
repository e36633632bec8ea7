"""Gazebo SDF worlds (versions 1.4 to 1.7) read into a tree of models, links and visual surfaces.

What is read:

* ``<world>`` with inline ``<model>``s and ``<include>``s; a file holding only ``<model>``s (a
  model's own ``model.sdf``) reads as a world of those models.
* ``<include><uri>model://NAME</uri>``: NAME is looked up on the model search path in order (the
  ``--models`` folders, then ``GAZEBO_MODEL_PATH``), as Gazebo does; a model folder's
  ``model.config`` names its SDF file (the highest version up to 1.7 is taken), or ``model.sdf``
  is used. The include's ``<name>`` renames the model and its ``<pose>`` replaces the model's own.
  ``<include>`` inside a ``<model>`` nests the included model.
* Poses: ``<pose>x y z roll pitch yaw</pose>`` on models, nested models, links, visuals and frames,
  each relative to its parent (world <- model <- nested model <- link <- visual), or, in SDF 1.7,
  to the frame named by ``relative_to`` (a link, nested model or ``<frame>`` of the same scope,
  ``__model__``, or ``world``).
* Visual geometry: ``<box>``, ``<cylinder>``, ``<sphere>``, ``<plane>`` and ``<mesh>`` (with
  ``<scale>``, ``<submesh>``) through :mod:`..meshes`. Collisions are not read: the simulator's
  renderer, lidar and ground truth all work on the visible geometry.
* Colours: ``<material><diffuse>``, then a PBR ``<albedo_map>``'s mean colour, then a
  ``<script>`` material (Gazebo's stock names or the model's OGRE scripts), then the mesh's own
  materials, then Gazebo's default grey.

Elements without geometry (physics, lights, plugins, joints, sensors, collisions, ...) are passed
over. Geometry that cannot be read (a missing mesh, ``<heightmap>``, ``<actor>``, an element this
reader does not know) is an error naming the file and the element; with ``keep_going`` it is
skipped and the rest is read.

The package splits the reader by job: :mod:`.elements` (files, versions, number lists),
:mod:`.frames` (poses and ``relative_to``), :mod:`.uris` (model search path, includes),
:mod:`.reader` (worlds, models, links), :mod:`.visuals` (geometry), :mod:`.colors` (materials)
and :mod:`.tree` (the records handed to assembly).
"""

from sage.scenes.importers.sdf.reader import read_world
from sage.scenes.importers.sdf.tree import (
    ImportedLink,
    ImportedModel,
    ImportedVisual,
    ImportedWorld,
    PrimitiveKind,
)

__all__ = ["ImportedLink", "ImportedModel", "ImportedVisual", "ImportedWorld", "PrimitiveKind", "read_world"]
