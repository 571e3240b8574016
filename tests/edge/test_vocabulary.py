import pytest

from edge import vocabulary as v


def test_seventeen_classes_in_three_categories_then_no_gesture():
    assert len(v.GESTURES) == 17 and v.CLASSES[-1] == v.NO_GESTURE and len(v.CLASSES) == 18
    counts = {c: sum(g.category is c for g in v.GESTURES) for c in v.Category}
    assert counts == {v.Category.STATIC: 6, v.Category.COARSE: 5, v.Category.FINE: 6, v.Category.NONE: 0}
    assert v.class_index("ONE") == 0 and v.class_index(v.NO_GESTURE) == 17
    assert v.category("KNOB") is v.Category.FINE and v.category(v.NO_GESTURE) is v.Category.NONE


def test_unknown_gesture_names_the_known_ones():
    with pytest.raises(KeyError, match="POINTING.*ONE, TWO"):
        v.gesture("POINTING")
