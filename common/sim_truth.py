"""What the built-in simulator knows about a frame that a real camera would not.

The simulator's perception stand-ins (DESIGN.md section 5.3) turn this ground truth into noisy sensor
outputs. A real robot never sends it, so every consumer treats it as optional.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SimTruth:
    """Per-pixel instance ids of one rendered frame and the labels needed to read them.

    ``instance_ids`` is int32 HxW with 0 for "no object" (structure or no hit); ``categories`` maps the
    ids visible in this frame to their category names; ``room_type`` is the room type the view
    mostly shows (not the room the camera stands in; "" when unknown).
    """

    instance_ids: np.ndarray
    categories: Mapping[int, str] = field(default_factory=dict)
    room_type: str = ""

    def __post_init__(self) -> None:
        ids = self.instance_ids
        if not isinstance(ids, np.ndarray) or ids.ndim != 2 or ids.dtype != np.int32:
            shape = getattr(ids, "shape", None)
            dtype = getattr(ids, "dtype", type(ids).__name__)
            raise ValueError(f"instance_ids must be an int32 HxW array, got dtype {dtype} shape {shape}")
        for key, value in self.categories.items():
            if not isinstance(key, int | np.integer) or int(key) < 1:
                raise ValueError(f"category keys must be instance ids >= 1, got {key!r}")
            if not isinstance(value, str) or not value:
                raise ValueError(f"category of instance {key} must be a non-empty string, got {value!r}")
