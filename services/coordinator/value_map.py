"""The semantic value map (thesis section 3.2, algorithm 4, eqs. 13 to 15) and its queries (algorithm 2,
eqs. 35 and 36).

One value channel per prompt (the target prompt, and the zero-shot prompt when the task has one) and one
confidence map shared by all channels, since confidence depends only on the viewing geometry. Each
similarity sample updates only the cells visible from its camera pose (ray cast in the SLAM grid), so an
update costs the area of one field of view, not the whole grid.

With ``value_map.fusion: vlfm`` the same map runs VLFM's update instead (Yokoyama et al. 2024,
bdaiinstitute/vlfm ``vlfm/mapping/value_map.py``), for the faithful VLFM baseline: the confidence of a
cell is cos^2 of its bearing scaled so the FOV edge maps to pi/2, lifted to [0.25, 1]; a new confidence
below 0.35 that is also below the stored one is ignored; otherwise value and confidence become the
confidence-weighted averages of stored and new (or, with ``vlfm_use_max_confidence``, the new ones where
the new confidence is higher). VLFM has no decay.

The temporal decay of algorithm 4 multiplies the whole map. Doing that literally would touch every cell
at every step, so the map is stored divided by the product of all decay factors so far (``_scale``):
decaying is then one multiplication of that scalar, and a rare renormalisation keeps the numbers in range.
Every value read from the map is the true, decayed value.
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.grid import GridGeometry

from .config import ValueMapConfig
from .grid import disk_cells, remap
from .visibility import Caster

_RENORMALISE_BELOW = 1e-3
VLFM_MIN_CONFIDENCE = 0.25
"""VLFM ``ValueMap._min_confidence``: the confidence at the edge of the field of view."""
VLFM_DECISION_THRESHOLD = 0.35
"""VLFM ``ValueMap._decision_threshold``: weaker new confidences that are below the stored one are ignored."""


def angular_confidence(bearing_rad: np.ndarray, sigma_rad: float) -> np.ndarray:
    """Thesis eq. 13: C_obs = exp(-1/2 (delta_theta / sigma)^2), confidence of a cell off the optical axis."""
    return np.exp(-0.5 * np.square(np.asarray(bearing_rad) / sigma_rad))


def angular_sigma_rad(fov_deg: float, sigma_fraction_of_fov: float) -> float:
    """Sigma of eq. 13 for a map that sees ``fov_deg`` wide: the same meaning in value and relevance maps."""
    return math.radians(fov_deg) * sigma_fraction_of_fov


def fused_value(value: np.ndarray, c_obs: np.ndarray, similarity: float, gain: float) -> np.ndarray:
    """Thesis eq. 14: V_t = V_{t-1} + alpha C_obs (s_t - V_{t-1}), the value moved toward the new score."""
    return value + gain * c_obs * (similarity - value)


def fused_confidence(confidence: np.ndarray, c_obs: np.ndarray, decay: float) -> np.ndarray:
    """Thesis eq. 15: C_t = max(lambda C_{t-1}, C_obs), so strong past observations are not diluted."""
    return np.maximum(decay * confidence, c_obs)


def vlfm_confidence(bearing_rad: np.ndarray, hfov_rad: float) -> np.ndarray:
    """VLFM's confidence cone: the bearing mapped from [0, hfov / 2] to [0, pi / 2], cos^2 of that,
    mapped from [0, 1] to [0.25, 1] (``_get_confidence_mask``)."""
    angle = np.abs(np.asarray(bearing_rad, dtype=np.float64)) / (0.5 * hfov_rad) * (0.5 * math.pi)
    return VLFM_MIN_CONFIDENCE + (1.0 - VLFM_MIN_CONFIDENCE) * np.square(np.cos(angle))


def vlfm_fuse(
    value: np.ndarray, confidence: np.ndarray, c_new: np.ndarray, scores: np.ndarray, use_max_confidence: bool
) -> tuple[np.ndarray, np.ndarray]:
    """VLFM ``ValueMap._fuse_new_data`` (fusion type "default") for K channels of N cells.

    ``value`` (K, N), ``confidence`` and ``c_new`` (N,), ``scores`` (K,). Returns the new (value,
    confidence). A cell with stored and new confidence 0 stays (0, 0), as VLFM's ``nan_to_num`` leaves it.
    """
    c_new = np.where((c_new < VLFM_DECISION_THRESHOLD) & (c_new < confidence), 0.0, c_new)
    s = np.asarray(scores, dtype=np.float64)[:, None]
    if use_max_confidence:
        higher = c_new > confidence
        return np.where(higher[None], s, value), np.where(higher, c_new, confidence)
    total = confidence + c_new
    safe = np.where(total > 0.0, total, 1.0)
    w_old, w_new = np.where(total > 0.0, confidence / safe, 0.0), np.where(total > 0.0, c_new / safe, 0.0)
    return value * w_old[None] + s * w_new[None], confidence * w_old + c_new * w_new


class ValueMap:
    """Per-prompt value channels and a shared confidence map on the SLAM grid."""

    def __init__(self, config: ValueMapConfig, camera_hfov_deg: float) -> None:
        self.config = config
        self.hfov_rad = math.radians(camera_hfov_deg)
        self.sigma_rad = angular_sigma_rad(camera_hfov_deg, config.angular_sigma_fraction_of_fov)
        self.geometry: GridGeometry | None = None
        self.n_channels = 1
        self._value: np.ndarray | None = None
        self._confidence: np.ndarray | None = None
        self._scale = 1.0
        self._decay_anchor: tuple[float, float] | None = None

    def reset(self, n_channels: int) -> None:
        """Clear every channel and the confidence (start of a new task)."""
        if n_channels < 1:
            raise ValueError(f"a value map needs at least one channel, got {n_channels}")
        self.n_channels = n_channels
        self._scale = 1.0
        self._decay_anchor = None
        if self.geometry is not None:
            self._allocate(self.geometry)

    def _allocate(self, geometry: GridGeometry) -> None:
        self._value = np.zeros((self.n_channels, *geometry.shape), dtype=np.float32)
        self._confidence = np.zeros(geometry.shape, dtype=np.float32)

    def set_geometry(self, geometry: GridGeometry) -> None:
        """Carry the map over when the SLAM grid grows or moves."""
        if geometry == self.geometry:
            return
        if self.geometry is None or self._value is None or self._confidence is None:
            self._allocate(geometry)
        else:
            self._value = remap(self._value, self.geometry, geometry, 0.0)
            self._confidence = remap(self._confidence, self.geometry, geometry, 0.0)
        self.geometry = geometry

    def _motion_gated_decay(self, x_m: float, y_m: float, observing: bool) -> float:
        """Algorithm 4 (a): the decay factor for this update, lambda after enough travel, else 1.

        The travel is measured from the pose of the last decay, not of the last update, so that slow
        motion sampled at a high rate still decays (once per ``decay_min_translation_m`` travelled).
        While the behavior tree observes (spins in place) the factor is 1.0, as in the thesis' tree.
        """
        if observing:
            return 1.0
        if self._decay_anchor is None:
            self._decay_anchor = (x_m, y_m)
            return 1.0
        if (
            math.hypot(x_m - self._decay_anchor[0], y_m - self._decay_anchor[1])
            > self.config.decay_min_translation_m
        ):
            self._decay_anchor = (x_m, y_m)
            return self.config.decay
        return 1.0

    def update(
        self,
        occupancy: np.ndarray,
        caster: Caster,
        similarities: np.ndarray,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        observing: bool,
    ) -> int:
        """Algorithm 4: decay, visibility, confidence-weighted fusion. Returns the number of cells updated.

        Similarities are clipped to [0, 1]: a negative cosine carries no evidence for the prompt, and the
        fusion downstream (eq. 34) needs scores in [0, 1].
        """
        if self.geometry is None or self._value is None or self._confidence is None:
            return 0
        scores = np.clip(np.asarray(similarities, dtype=np.float64).reshape(-1), 0.0, 1.0)
        if scores.size != self.n_channels:
            raise ValueError(
                f"expected {self.n_channels} similarity values (one per prompt), got {scores.size}"
            )

        cells = caster.cast(
            occupancy,
            self.geometry,
            x_m,
            y_m,
            yaw_rad,
            self.hfov_rad,
            self.config.max_range_m,
        )
        in_view = (cells.range_m >= self.geometry.resolution_m) & (
            np.abs(cells.bearing_rad) <= 0.5 * self.hfov_rad
        )
        # flat indices into the (rows, cols) planes: one gather and one scatter per plane, no 2D indexing
        cells_flat = cells.rows[in_view] * self.geometry.cols + cells.cols[in_view]
        if self.config.fusion == "vlfm":
            return self._update_vlfm(
                cells_flat, vlfm_confidence(cells.bearing_rad[in_view], self.hfov_rad), scores
            )

        decay = self._motion_gated_decay(x_m, y_m, observing)
        previous_scale = self._scale
        self._scale *= decay  # step (a) for every cell at once
        c_obs = angular_confidence(cells.bearing_rad[in_view], self.sigma_rad)
        confidence = self._confidence.reshape(-1)
        previous_confidence = confidence[cells_flat] * previous_scale
        update = (previous_confidence * decay + c_obs) > 0.0
        if not update.all():
            cells_flat, c_obs, previous_confidence = (
                cells_flat[update],
                c_obs[update],
                previous_confidence[update],
            )
        for k in range(self.n_channels):
            channel = self._value[k].reshape(-1)
            value = channel[cells_flat] * self._scale
            channel[cells_flat] = (
                fused_value(value, c_obs, float(scores[k]), self.config.update_gain) / self._scale
            )
        confidence[cells_flat] = fused_confidence(previous_confidence, c_obs, decay) / self._scale

        if self._scale < _RENORMALISE_BELOW:
            self._value *= self._scale
            self._confidence *= self._scale
            self._scale = 1.0
        return int(cells_flat.size)

    def _update_vlfm(self, cells_flat: np.ndarray, c_new: np.ndarray, scores: np.ndarray) -> int:
        """VLFM's fusion of one sample into the cells in view (no decay, so the stored scale stays 1)."""
        assert self._value is not None and self._confidence is not None
        values = self._value.reshape(self.n_channels, -1)
        confidence = self._confidence.reshape(-1)
        value, fused_confidence_ = vlfm_fuse(
            values[:, cells_flat].astype(np.float64),
            confidence[cells_flat].astype(np.float64),
            c_new,
            scores,
            self.config.vlfm_use_max_confidence,
        )
        values[:, cells_flat] = value
        confidence[cells_flat] = fused_confidence_
        return int(cells_flat.size)

    def values(self, channel: int = 0) -> np.ndarray:
        """A copy of one value channel (true, decayed values)."""
        if self._value is None:
            raise ValueError("the value map has no grid yet")
        return self._value[channel] * np.float32(self._scale)

    def confidence(self) -> np.ndarray:
        """A copy of the confidence map (true, decayed values)."""
        if self._confidence is None:
            raise ValueError("the value map has no grid yet")
        return self._confidence * np.float32(self._scale)

    def max_score(self, xy_m: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Algorithm 2 for N points: (max value within the radius, maximum over channels; observed flag).

        A cell counts once it has been observed (confidence above zero); a point with no observed cell in
        range is unobserved and scores 0. Taking the maximum over channels lets the zero-shot prompt ("a
        door leading to a bed") and the target prompt both pull exploration.
        """
        n = xy_m.shape[0]
        if self.geometry is None or self._value is None or self._confidence is None or n == 0:
            return np.zeros(n), np.zeros(n, dtype=bool)
        rows, cols, valid, _ = disk_cells(self.geometry, xy_m, radius_m, distances=False)
        flat = rows * self.geometry.cols + cols  # 1D takes: several times faster than 2D indexing
        observed = valid & (self._confidence.reshape(-1)[flat] > 0.0)
        channels = self._value.reshape(self.n_channels, -1)[:, flat]
        values = np.where(observed[None], channels, 0.0).max(axis=(0, 2)) * self._scale
        return values.astype(np.float64), observed.any(axis=1)

    def median_score(self, xy_m: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
        """VLFM's frontier value for N points: the median of the cells with a value above 0 within the
        radius (``pixel_value_within_radius``, its default reduction), maximum over channels; a point
        with no such cell is unobserved and scores 0 (VLFM: -1, below every observed value, too)."""
        n = xy_m.shape[0]
        if self.geometry is None or self._value is None or n == 0:
            return np.zeros(n), np.zeros(n, dtype=bool)
        rows, cols, valid, _ = disk_cells(self.geometry, xy_m, radius_m, distances=False)
        values = self._value[:, rows, cols] * self._scale
        seen = valid[None] & (values > 0.0)
        count = seen.sum(axis=2)
        ordered = np.sort(np.where(seen, values, np.inf), axis=2)  # the unseen sort last
        low = np.take_along_axis(ordered, np.maximum(count - 1, 0)[..., None] // 2, axis=2)[..., 0]
        high = np.take_along_axis(ordered, (count // 2)[..., None], axis=2)[..., 0]
        pooled = np.where(count > 0, 0.5 * (low + high), 0.0).max(axis=0)
        return pooled.astype(np.float64), np.asarray(seen.any(axis=(0, 2)))

    def mean_value(self, xy_m: np.ndarray, radius_m: float, channel: int = 0) -> np.ndarray:
        """Thesis eqs. 35 and 36: s_map = mean value over the observed cells within r_v (0 if none)."""
        n = xy_m.shape[0]
        if self.geometry is None or self._value is None or self._confidence is None or n == 0:
            return np.zeros(n)
        rows, cols, valid, _ = disk_cells(self.geometry, xy_m, radius_m, distances=False)
        flat = rows * self.geometry.cols + cols
        observed = valid & (self._confidence.reshape(-1)[flat] > 0.0)
        total = np.where(observed, self._value[channel].reshape(-1)[flat], 0.0).sum(axis=1) * self._scale
        count = observed.sum(axis=1)
        return np.where(count > 0, total / np.maximum(count, 1), 0.0)
