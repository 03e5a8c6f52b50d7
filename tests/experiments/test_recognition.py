"""The recognition experiment's scoring: precision, recall, false "found", confusion."""

from __future__ import annotations

from experiments.recognition import confusion, scores


def _row(label, state, confidence, right, under="background", rival=""):
    return {
        "label": label, "state": state, "confidence": confidence, "right": int(right),
        "under_window": under, "rival": rival,
    }  # fmt: skip


ROWS = [
    _row("cup", "present", 2.0, True, "cup"),  # true positive
    _row("cup", "present", 0.2, True, "cup"),  # below the threshold: a miss
    _row("cup", "present", 1.5, False),  # found on the background: a false positive and a miss
    _row("cup", "absent", 0.9, False, "soup_can"),  # false "found" on an absent prop
    _row("cup", "absent", 3.0, False, "soup_can", rival="soup_can"),  # beaten: not found
    _row("cup", "ignored", 2.0, False),  # ignored views count neither way
    _row("soup_can", "present", 1.1, True, "soup_can"),
]


def test_scores_count_hits_misses_and_false_found():
    s = scores(ROWS, threshold=0.5)
    assert (s["present"], s["absent"]) == (4, 2)
    assert s["precision"] == round(2 / 4, 3)  # 2 right of 4 found (outside ignored views)
    assert s["recall"] == round(2 / 4, 3)
    assert s["false_found_absent"] == 0.5
    assert s["f1"] == 0.5
    strict = scores(ROWS, threshold=1.2)
    assert strict["recall"] == 0.25 and strict["false_found_absent"] == 0.0


def test_confusion_rows_say_what_lies_under_the_window():
    table = confusion(ROWS, ["cup", "soup_can"], threshold=0.5)
    header, rows = table[0], {r[0]: dict(zip(table[0], r, strict=True)) for r in table[1:]}
    assert header[-2:] == ["background", "not found"]
    assert rows["cup (present)"]["cup"] == 1 and rows["cup (present)"]["background"] == 1
    assert rows["cup (present)"]["not found"] == 1
    assert rows["cup (absent)"]["soup_can"] == 1 and rows["cup (absent)"]["not found"] == 1
