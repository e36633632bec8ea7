"""Camera, frame and grid geometry that more than one service needs, written once.

Every service meets the same few ideas: a pinhole camera and its pixel convention (:mod:`.camera`),
rigid transforms and planar headings (:mod:`.frames`), the RGB-D frame a core accepts (:mod:`.rgbd`),
point clouds grouped by proximity (:mod:`.clustering`) and the 2D map grid with its cell codes
(:mod:`.grid`). Keeping one copy of each means a detector and a memory fed the same frame agree on
what is valid and where each pixel lands.
"""
