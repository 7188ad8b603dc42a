"""§3.2.2: transitive frames take the class of the nearest confident frame, or are undetermined."""

import numpy as np
import pytest

from gestures.hand_images.postprocess import UNDETERMINED_INDEX, resolve_transitive


def scores(*rows):
    return np.array(rows, dtype=float)


def test_confident_frames_keep_their_class():
    s = scores([0.95, 0.05, 0], [0.02, 0.97, 0.01])
    assert list(resolve_transitive(s)) == [0, 1]


def test_uncertain_frame_takes_the_class_of_the_nearest_confident_frame():
    # like frame 2 of Fig. 18: top score 0.6 for class 0, the next frame is sure of class 1
    s = scores([0.92, 0.08, 0], [0.6, 0.4, 0], [0.05, 0.93, 0.02], [0.05, 0.93, 0.02])
    s[0] = [0.2, 0.2, 0.6]   # the preceding frame is not confident
    assert resolve_transitive(s)[1] == 1


def test_the_following_frame_wins_a_tie_in_distance():
    s = scores([0.95, 0.05, 0], [0.3, 0.7, 0], [0, 0.05, 0.95])
    assert resolve_transitive(s)[1] == 2


def test_a_frame_with_every_score_below_a_half_is_undetermined():
    # like frame 21 of Fig. 18
    s = scores([0.95, 0.05, 0], [0.4, 0.35, 0.25])
    assert resolve_transitive(s)[1] == UNDETERMINED_INDEX


def test_frames_without_a_hand_are_undetermined_and_far_uncertain_frames_keep_their_class():
    s = np.full((12, 3), np.nan)
    s[0] = [0.95, 0.05, 0]
    s[11] = [0.3, 0.7, 0]
    out = resolve_transitive(s, max_distance=6)
    assert out[0] == 0
    assert all(out[1:11] == UNDETERMINED_INDEX)
    assert out[11] == 1   # 11 frames from the only confident frame: not transitive, its own class


def test_scores_must_be_a_matrix():
    with pytest.raises(ValueError, match="frames, classes"):
        resolve_transitive(np.zeros(5))
