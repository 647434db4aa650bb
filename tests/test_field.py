"""Descriptor field: invariances, numpy/torch parity, weight files without pickle."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.synthetic import RigidMotion
from core.errors import BadInput
from core.field.descriptor import (
    DescriptorField,
    FieldConfig,
    gather_neighbourhoods,
    load_field,
    parameter_shapes,
    save_field,
)
from core.field.forward import FusedWeights, forward, softmax_over_keys
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene
from core.scene.labels import NUM_CLASSES
from core.scene.scene import Scene, SceneObject

SMALL = FieldConfig(num_classes=NUM_CLASSES, layers=2, heads=4, ff=32, out_dim=16, max_tokens=12)


@pytest.fixture(scope="module")
def weights():
    return load_field(load_preset("untrained").field_path)


def moved(scene: Scene, motion: RigidMotion) -> Scene:
    return Scene(tuple(SceneObject(o.id, o.label, motion.apply(o.points)) for o in scene.objects),
                 None if scene.corners is None else motion.apply(scene.corners))


@pytest.mark.parametrize("mirror", [False, True])
def test_field_invariant_to_rigid_motion_and_mirror(pair, weights, mirror):
    target, _, _ = pair
    motion = RigidMotion(0.7, np.array([3.0, -2.0, 0.5]), mirror)
    field = DescriptorField(weights)
    kp, _ = build_keypoint_scene(target)
    kp2, _ = build_keypoint_scene(moved(target, motion))
    rng = np.random.default_rng(1)
    queries = np.concatenate([kp.points[::7], rng.uniform([0, 0, 0], [8, 8, 2], (200, 3))])
    d1 = field.describe(kp, queries)
    d2 = field.describe(kp2, motion.apply(queries))
    assert np.abs(d1 - d2).max() < 1e-4
    # and the field is not trivially constant: different places differ
    assert np.linalg.norm(d1 - d1.mean(axis=0), axis=1).mean() > 0.05


def test_outputs_unit_length(pair, weights):
    kp, _ = build_keypoint_scene(pair[0])
    d = DescriptorField(weights).describe(kp, kp.points[:100])
    assert d.shape == (100, weights.config.out_dim)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)


def test_neighbourhood_cap_is_the_nearest_and_deterministic(pair):
    kp, _ = build_keypoint_scene(pair[0])
    q = kp.points[:50] + 0.01
    nb = gather_neighbourhoods(kp, q, radius=0.75, max_tokens=8)
    nb2 = gather_neighbourhoods(kp, q, radius=0.75, max_tokens=8)
    assert np.array_equal(nb.distance, nb2.distance) and np.array_equal(nb.mask, nb2.mask)
    d_all = np.linalg.norm(q[:, None] - kp.points[None], axis=2)
    for i in range(len(q)):
        inside = np.sort(d_all[i][d_all[i] < 0.75])[:8] / 0.75
        np.testing.assert_allclose(nb.distance[i][nb.mask[i]], inside, atol=1e-6)
    far = gather_neighbourhoods(kp, np.array([[100.0, 100.0, 100.0]]), 0.75, 8)
    assert not far.mask.any()


def test_torch_and_numpy_agree(pair):
    torch_field = pytest.importorskip("core.train.field_torch")
    cfg = FieldConfig(num_classes=NUM_CLASSES)
    w = torch_field.seeded_field(cfg, seed=3)
    kp, _ = build_keypoint_scene(pair[0])
    rng = np.random.default_rng(0)
    q = np.concatenate([kp.points, rng.uniform(-1, 9, (300, 3))])
    a = DescriptorField(w, backend="numpy").describe(kp, q)
    b = DescriptorField(w, backend="torch").describe(kp, q)
    assert np.abs(a - b).max() < 1e-5
    # export -> load_weights -> export is lossless
    again = torch_field.export_weights(torch_field.load_weights(w))
    for k in w.arrays:
        assert np.array_equal(w.arrays[k], again.arrays[k])


def test_weight_file_round_trip(tmp_path):
    from core.train.field_torch import seeded_field
    w = seeded_field(SMALL, seed=1, meta={"trained": False})
    path = tmp_path / "w.npz"
    save_field(w, path)
    back = load_field(path)
    assert back.config == SMALL and back.meta == {"trained": False}
    assert set(back.arrays) == set(parameter_shapes(SMALL))


def test_weight_file_never_unpickles(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, __header__=np.array([{"format": "x"}], dtype=object))
    with pytest.raises(BadInput, match="not a field weight file"):
        load_field(path)


def test_weight_file_shape_mismatch_is_reported(tmp_path):
    from core.train.field_torch import seeded_field
    w = seeded_field(SMALL, seed=1)
    arrays = dict(w.arrays)
    arrays["head.w"] = arrays["head.w"][:, :3]
    path = tmp_path / "bad.npz"
    save_field(type(w)(w.config, arrays, {}), path)
    with pytest.raises(BadInput, match="head.w"):
        load_field(path)


def _paired(seed: int) -> "FieldWeights":
    """A seeded network with a random (non-zero) pairwise-distance attention bias."""
    torch_field = pytest.importorskip("core.train.field_torch")
    from core.field.descriptor import FieldWeights
    w = torch_field.seeded_field(FieldConfig(num_classes=NUM_CLASSES, pair_hidden=8), seed=seed)
    rng = np.random.default_rng(seed)
    arrays = dict(w.arrays)
    for k in ("pair.w2", "pair.b2"):
        arrays[k] = rng.normal(0, 1.0, arrays[k].shape).astype(np.float32)
    return FieldWeights(w.config, arrays, w.meta)


def test_pair_bias_parity_and_invariance(pair):
    torch_field = pytest.importorskip("core.train.field_torch")
    w = _paired(4)
    kp, _ = build_keypoint_scene(pair[0])
    rng = np.random.default_rng(0)
    q = np.concatenate([kp.points[::3], rng.uniform(-1, 9, (200, 3))])
    a = DescriptorField(w, backend="numpy").describe(kp, q)
    b = DescriptorField(w, backend="torch").describe(kp, q)
    assert np.abs(a - b).max() < 1e-5
    motion = RigidMotion(-1.3, np.array([2.0, 5.0, 0.0]), True)
    kp2, _ = build_keypoint_scene(moved(pair[0], motion))
    assert np.abs(DescriptorField(w).describe(kp2, motion.apply(q)) - a).max() < 1e-4
    # the bias changes the field, and the file round trip keeps it
    plain = dict(w.arrays, **{"pair.w2": np.zeros_like(w.arrays["pair.w2"]),
                              "pair.b2": np.zeros_like(w.arrays["pair.b2"])})
    from core.field.descriptor import FieldWeights
    assert np.abs(DescriptorField(FieldWeights(w.config, plain)).describe(kp, q) - a).max() > 1e-3
    again = torch_field.export_weights(torch_field.load_weights(w))
    assert all(np.array_equal(w.arrays[k], again.arrays[k]) for k in w.arrays)


def test_zero_pair_bias_is_the_field_without_it(pair):
    """Fine-tuning adds the bias at zero: the start is exactly the initial field."""
    torch_field = pytest.importorskip("core.train.field_torch")
    base = torch_field.seeded_field(FieldConfig(num_classes=NUM_CLASSES), seed=5)
    model = torch_field.TorchDescriptorField(FieldConfig(num_classes=NUM_CLASSES, pair_hidden=8))
    torch_field.initialise_from(model, base)
    grown = torch_field.export_weights(model)
    kp, _ = build_keypoint_scene(pair[0])
    q = kp.points[::5]
    assert np.abs(DescriptorField(grown).describe(kp, q) - DescriptorField(base).describe(kp, q)).max() < 1e-6
    with pytest.raises(ValueError, match="does not fit"):
        torch_field.initialise_from(torch_field.TorchDescriptorField(
            FieldConfig(num_classes=NUM_CLASSES, ff=64)), base)


def test_neighbourhood_offsets_match_the_distances(pair):
    kp, _ = build_keypoint_scene(pair[0])
    nb = gather_neighbourhoods(kp, kp.points[:40] + 0.02, radius=0.75, max_tokens=10)
    np.testing.assert_allclose(np.linalg.norm(nb.offsets, axis=2), nb.distance, atol=1e-5)
    assert not np.any(nb.offsets[~nb.mask])
    d = nb.pair_distance()
    assert d.shape == (40, nb.distance.shape[1], nb.distance.shape[1])
    np.testing.assert_allclose(d, d.transpose(0, 2, 1), atol=1e-6)


@pytest.mark.parametrize("layers", [1, 3])
def test_buckets_threads_and_lonely_queries_agree_with_torch(pair, layers):
    """The bucketed, fused numpy forward: any bucket size or thread count, queries
    without neighbours, a one-layer network; torch is the unfused reference."""
    torch_field = pytest.importorskip("core.train.field_torch")
    w = _paired(6) if layers == 3 else torch_field.seeded_field(
        FieldConfig(num_classes=NUM_CLASSES, layers=1, pair_hidden=8), seed=6)
    kp, _ = build_keypoint_scene(pair[0])
    rng = np.random.default_rng(2)
    q = np.concatenate([kp.points[::4], rng.uniform(-1, 9, (150, 3)), [[100.0, 100.0, 100.0]]])
    reference = DescriptorField(w, backend="torch").describe(kp, q)
    for tokens, threads in [(64, 1), (64, 2), (100_000, 2)]:
        d = DescriptorField(w, bucket_tokens=tokens, threads=threads).describe(kp, q)
        assert np.abs(d - reference).max() < 1e-5
    # one padded bucket (neighbour counts from 0 to 8 together), as torch sees it
    nb = gather_neighbourhoods(kp, q, 0.75, 8)
    assert not nb.mask.all()
    padded = forward(FusedWeights.of(w), nb)
    assert np.abs(padded - torch_field.numpy_interface(w)(nb)).max() < 1e-5


def test_softmax_over_keys_survives_a_column_far_below_its_slab():
    """One shift per (head, query) slab; a column whose exponentials would all underflow
    under it (here 500 below) is shifted by its own maximum, so every column is a softmax."""
    rng = np.random.default_rng(0)
    scores = rng.standard_normal((2, 3, 5, 4)).astype(np.float32)
    scores[1, 2, :, 1] -= 500.0
    weights, total = softmax_over_keys(scores.copy())
    expected = np.exp(scores - scores.max(axis=2, keepdims=True))
    expected /= expected.sum(axis=2, keepdims=True)
    np.testing.assert_allclose(weights / total[:, :, None, :], expected, atol=1e-6)
    assert np.all(np.isfinite(total)) and np.all(total > 0)


def test_describe_keeps_its_threads_across_calls(pair):
    """The bucket threads start once per field and serve every later call, with the same
    features as one thread."""
    import threading

    def field_threads() -> set[int]:
        return {t.ident for t in threading.enumerate() if t.name.startswith("descriptor-field")}

    w = load_field(load_preset("trained").field_path)
    kp, _ = build_keypoint_scene(pair[0])
    before = field_threads()
    field = DescriptorField(w, bucket_tokens=64, threads=2)
    first = field.describe(kp, kp.points[::2])
    started = field_threads() - before
    again = field.describe(kp, kp.points[::2])
    assert (1 <= len(started) <= 2) if field.workers > 1 else not started   # one BLAS thread needed
    assert field_threads() - before == started
    assert np.array_equal(first, again)
    np.testing.assert_allclose(DescriptorField(w, threads=1).describe(kp, kp.points[::2]), first,
                               atol=1e-6)


def test_each_bundled_preset_names_its_field():
    from core.estimator import Estimator
    from core.field.handcrafted import HandcraftedField
    from core.preset import available_presets

    assert {"default", "trained", "untrained"} <= set(available_presets())
    assert isinstance(Estimator(load_preset(None)).field, HandcraftedField)
    trained = Estimator(load_preset("trained")).field
    assert isinstance(trained, DescriptorField) and load_field(load_preset("trained").field_path).meta["trained"]
    assert Estimator(load_preset(None), backend="torch").field == HandcraftedField()   # numpy alone
