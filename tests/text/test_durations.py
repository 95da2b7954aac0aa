"""Duration model and timing of planned units (DESIGN.md §3, durations without an alignment)."""

import pytest

from unitsel.text.durations import DurationModel, PlannedUnit, time_plan


def test_rate_scales_durations_and_pauses():
    slow, fast = DurationModel("zh"), DurationModel("zh", rate=2.0)
    assert fast.mean("a") == pytest.approx(slow.mean("a") / 2)
    assert fast.pause("。") == pytest.approx(slow.pause("。") / 2)


def test_pause_order_follows_the_mark():
    m = DurationModel("zh")
    assert 0 < m.pause("、") < m.pause("，") < m.pause("。")
    assert m.pause("“") == 0


def test_invalid_rate():
    with pytest.raises(ValueError, match="speaking rate"):
        DurationModel("zh", rate=0)


def test_split_keeps_the_word_boundaries_exactly():
    pieces = DurationModel("en").split(["B", "IH", "N"], 0.5, 0.9)
    assert pieces[0][0] == 0.5 and pieces[-1][1] == 0.9
    assert all(a < b for a, b in pieces)
    assert pieces[1][1] - pieces[1][0] > pieces[0][1] - pieces[0][0]  # vowel longer


def test_fit_uses_measured_means_with_enough_samples():
    model = DurationModel.fit("zh", {"a": [0.1, 0.2, 0.3], "b": [0.05]})
    assert model.means == {"a": pytest.approx(0.2)}
    assert model.mean("b") == DurationModel("zh").default_mean("b")
    again = DurationModel.from_dict(model.to_dict())
    assert again.mean("a") == pytest.approx(0.2)


def test_time_plan_adds_edges_and_merges_pauses():
    plan = [PlannedUnit("n", word=0), PlannedUnit("i", tone=2, word=0),
            PlannedUnit("sil", mark="，"), PlannedUnit("sil", mark="。")]
    utt = time_plan("zh", plan, [("你", "ni2")])
    assert utt.labels == ["sil", "n", "i", "sil"]
    assert utt[-1].duration == pytest.approx(DurationModel("zh").pause("。"))
    utt.validate()
    assert utt.words[0].start == utt[1].start and utt.words[0].end == utt[2].end
    assert utt.context(0, -1) == "sil" and utt.context(1, 1) == "i"
