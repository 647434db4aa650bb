"""The benchmark's metered field (core/bench/metered.py): what the field's rate is counted on."""
from __future__ import annotations

import numpy as np
import pytest

from core.bench.metered import MeteredField, field_flops
from core.field.descriptor import DescriptorField, load_field
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene


def test_field_flops_grow_with_the_neighbours_and_count_empty_queries():
    cfg = load_field(load_preset("trained").field_path).config
    flops = field_flops(cfg, np.array([0, 1, 8, 32]))
    assert np.all(np.diff(flops) > 0) and flops[0] > 0      # [CLS] and the head run anyway


def test_metered_field_counts_every_call_and_splits_them_by_size(pair):
    field = MeteredField(DescriptorField(load_field(load_preset("trained").field_path)))
    kp, _ = build_keypoint_scene(pair[0])
    small, large = kp.points[:30], kp.points[:250]
    values = field.describe(kp, small)
    field.describe(kp, large)
    assert np.array_equal(values, field.field.describe(kp, small))   # metering changes nothing
    assert field.queries == 280 and len(field.calls) == 2
    assert field.flops == pytest.approx(sum(c[1] for c in field.calls))
    bands = field.by_call_size(edges=(100,))
    assert [(b["queries_from"], b["queries_below"], b["calls"], b["queries"]) for b in bands] == \
        [(0, 100, 1, 30), (100, None, 1, 250)]
    assert sum(b["share_of_seconds"] for b in bands) == pytest.approx(1.0, abs=0.002)
    assert all(b["achieved_gflops"] > 0 for b in bands)
    field.reset()
    assert field.queries == 0 and not field.calls and field.by_call_size() == []


def test_a_hand_crafted_field_is_metered_for_its_queries_and_time_alone(pair):
    from core.bench.estimate import field_report, targets
    from core.field.handcrafted import HandcraftedField

    field = MeteredField(HandcraftedField())
    kp, _ = build_keypoint_scene(pair[0])
    values = field.describe(kp, kp.points[:40])
    assert np.array_equal(values, HandcraftedField().describe(kp, kp.points[:40]))
    assert not field.is_network and field.queries == 40 and field.flops == 0.0 and field.seconds > 0
    report = field_report(field, matmul=1e9)
    assert report["kind"] == "handcrafted" and report["queries_evaluated"] == 40
    assert "fraction_of_matmul" not in report
    run = {"field": report, "total_s_by_reference_objects": {"10": 0.1, "300": 0.2},
           "fastest_total_s_by_reference_objects": {"10": 0.1, "300": 0.2}}
    assert "field_fraction_of_matmul" not in targets(run, None)
    assert targets(run, None)["t300_over_t10"]["met"]
