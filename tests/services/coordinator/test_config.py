"""Configuration: DESIGN.md section 6 defaults and validation messages (the manifest is checked in tests/common)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from sage.services.coordinator.config import CoordinatorConfig


def test_defaults_are_the_design_values():
    c = CoordinatorConfig()
    assert (
        c.frontiers.value_query_radius_m,
        c.frontiers.min_cluster_cells,
        c.frontiers.max_cluster_cells,
    ) == (
        0.3,
        5,
        500,
    )
    v = c.value_map
    assert (v.angular_sigma_fraction_of_fov, v.update_gain, v.max_range_m, v.decay) == (
        0.125,
        0.01,
        10.0,
        0.999,
    )
    assert (c.camera.hfov_deg, c.robot_radius_m) == (79.0, 0.18)
    r = c.relevance
    assert [m.sector_fov_deg for m in (r.exploration, r.memory, r.detection)] == [70.0] * 3
    assert [m.max_range_m for m in (r.exploration, r.memory, r.detection)] == [3.0, 3.5, 3.5]
    assert [m.radial_sigma_fraction_of_range for m in (r.exploration, r.memory, r.detection)] == [
        0.2,
        0.5,
        0.5,
    ]
    assert [m.angular_sigma_fraction_of_fov for m in (r.exploration, r.memory, r.detection)] == [
        0.1,
        0.2,
        0.1,
    ]
    assert [m.increment for m in (r.exploration, r.memory, r.detection)] == [0.5, 0.03, 0.015]
    assert r.detection.exempt_min_score == 0.8
    f = c.fusion
    assert (f.beta, f.alpha_prox, f.r_prox_m, f.r_cost_m, f.min_cost_weight) == (0.6, 0.2, 5.0, 0.5, 0.3)
    assert (f.lambda_det, f.lambda_map, f.lambda_mem, f.sigma_mem_m) == (1.0, 1.0, 1.0, 0.5)
    d = c.detection
    assert (d.soft_threshold, d.hard_threshold, d.sustained_s) == (0.6, 0.8, 1.0)
    assert (c.behavior.top_k, c.behavior.observe_half_range_rad) == (10, 0.523)
    assert c.clearance_m == pytest.approx(0.25)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"frontiers": {"min_cluster_cells": 600}}, "must not exceed max_cluster_cells"),
        ({"detection": {"soft_threshold": 0.9}}, "must not exceed hard_threshold"),
        ({"behavior": {"approach_min_distance_m": 1.2}}, "must be below approach_max_distance_m"),
        (
            {
                "relevance": {
                    "memory": {
                        "max_range_m": 3.5,
                        "radial_sigma_fraction_of_range": 0.5,
                        "angular_sigma_fraction_of_fov": 0.2,
                        "increment": 0.03,
                        "decay": 0.999,
                        "max_value": 0.5,
                    }
                }
            },
            "suppress_threshold",
        ),
        ({"fusion": {"variant": "detector+vlm"}}, "variant"),
        ({"fusion": {"beta": 1.5}}, "beta"),
        ({"value_map": {"max_range": 10.0}}, "Extra inputs are not permitted"),
    ],
)
def test_bad_values_fail_with_a_message_naming_the_problem(data, message):
    with pytest.raises(ValidationError, match=message):
        CoordinatorConfig.model_validate(data)
