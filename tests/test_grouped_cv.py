"""Every cross-validation over grouped rows keeps each group on one side: the outer studies and
the grid searches inside their training parts."""

import numpy as np
import pytest

from tvgd.cv import grouped_splits, inner_cv
from tvgd.errors import SettingsError


def assert_grouped(splits, groups):
    """No group has rows in both the training and the test part of any split."""
    groups = np.asarray(groups)
    splits = list(splits)
    assert splits
    for train, test in splits:
        assert not set(groups[train]) & set(groups[test]), (sorted(set(groups[train]) & set(groups[test])))
        assert len(train) and len(test)


def grouped_rows(n_groups=8, per_group=6, seed=0):
    rng = np.random.default_rng(seed)
    groups = np.repeat(np.arange(n_groups), per_group)
    rng.shuffle(groups)                         # interleaved, as rows come from a builder
    x = rng.normal(size=(len(groups), 4)) + groups[:, None] * 0.3
    y = (x[:, 0] + rng.normal(0, 0.5, len(groups)) > np.median(x[:, 0])).astype(int)
    return x, y, groups


def test_the_helpers_keep_groups_apart_and_fall_back_without_groups():
    _, y, groups = grouped_rows()
    assert_grouped(grouped_splits(groups, 4, 0), groups)
    assert_grouped(inner_cv(3, groups, 0), groups)
    with pytest.raises(SettingsError, match="needs at least 9 scenes, the data has 8"):
        grouped_splits(groups, 9, 0, "scenes")
    # one group (a per-object study): no groups to keep apart, stratified folds instead
    assert inner_cv(3, np.zeros(10), 0).__class__.__name__ == "StratifiedKFold"
    assert inner_cv(3, None, 0, classifier=False).__class__.__name__ == "KFold"


def test_stability_tuned_models_grid_search_over_objects():
    from tvgd.stability.models import make_model
    x, y, groups = grouped_rows()
    model = make_model("tuned_ensemble", groups=groups).fit(x, y)
    for _, member in model.estimators:
        assert_grouped(member.cv, groups)
    assert_grouped(make_model("tuned_lr", groups=groups).cv, groups)


def test_stability_object_wise_study_and_its_inner_searches_are_grouped(monkeypatch):
    from tvgd.stability import models, studies
    from tvgd.stability.table import TactileTable
    x, y, groups = grouped_rows()
    table = TactileTable(x, y, np.array([f"obj{g}" for g in groups]), source="synthetic")
    groups = table.groups
    s = studies.StudySettings(models=("svc", "lr"), folds=3, object_folds=4, workers=1, progress=False)
    assert_grouped(studies.object_wise_splits(table, s), groups)
    seen = []
    make = models.make_model

    def spy(name, *a, groups=None, **k):
        seen.append(groups)
        return make(name, *a, groups=groups, **k)
    monkeypatch.setattr(studies, "make_model", spy)
    split = studies.object_wise_splits(table, s)[0]
    studies.split_accuracies(x, y, *split, ("tuned_lr",), groups=groups)
    np.testing.assert_array_equal(seen[0], groups[split[0]])        # the training part's objects


def test_height_regressor_searches_and_study_folds_are_grouped_by_scene():
    from tvgd.height.regression import make_regressor, outer_folds
    x, y, groups = grouped_rows()
    assert_grouped(outer_folds(groups, 4, 0), groups)
    search = make_regressor("linear", groups=groups)
    assert_grouped(search.cv, groups)
    search.fit(x, y.astype(float))
