"""Scene importers: Gazebo SDF worlds and ROS map_server floor plans into the simulator's scene format.

Both importers end in the same :class:`~sage.common.scene.Scene` the procedural generator
writes (``scene.json`` plus mesh files next to it), so rendering, ground truth, the demo and the
evaluation run on an imported scene exactly as on a generated one. The pure parts (pose algebra,
Collada parsing, labelling, slicing, scene assembly) take arrays and small records; file access
lives in :mod:`.sdf` (a package), :mod:`.meshes`, :mod:`.files` and the command line in :mod:`.cli`.
"""
