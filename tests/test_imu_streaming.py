import copy

import numpy as np
import pytest

from gestures.errors import NonFiniteSampleError, SampleRateError, StreamError, TimestampError
from gestures.base import GestureEvent, StreamingFrontEnd
from gestures.imu.recogniser import recognise_session
from gestures.imu.streaming import StreamingRecogniser
from tests.imu_helpers import session, small_model


def _commands(events):
    return [e.label for e in events]


def test_streaming_gives_the_offline_decisions_with_posteriors_and_latency():
    model = small_model()
    s = session(0, 4)  # held out
    offline = recognise_session(model, s.samples)
    stream = StreamingRecogniser(model)
    assert isinstance(stream, StreamingFrontEnd)
    events = stream.run(s.timestamps, s.samples)
    assert all(isinstance(e, GestureEvent) for e in events)
    assert [model.commands.index(e.label) for e in events] == [d.upper for d in offline]
    assert [model.commands.index(e.details["lower_command"]) for e in events] == [d.lower for d in offline]
    for e in events:
        posterior = e.details["posterior"]
        assert posterior.shape == (5,) and posterior.sum() == pytest.approx(1.0)
        assert e.details["index"] == int(np.argmax(posterior)) and e.confidence == posterior.max()
        assert e.details["detected_time"] > e.end > e.start
        assert e.segment.start_time == e.start and e.segment.end_time == e.end
        assert e.latency > 0.0 and e.details["compute_s"] > 0.0
    correct = sum(e.label == model.commands[g.command] for e, g in zip(events, s.segments))
    assert len(events) >= 18 and correct >= 16


def test_the_lower_layer_alone_can_be_streamed():
    model = small_model()
    s = session(1, 4)
    events = StreamingRecogniser(model, use_upper=False).run(s.timestamps, s.samples)
    assert all(e.details["posterior"] is None and e.label == e.details["lower_command"] for e in events)


def test_nan_samples_are_rejected_and_change_nothing():
    model = small_model()
    s = session(0, 4)
    n = s.segments[1].end + 300
    clean = StreamingRecogniser(model).run(s.timestamps[:n], s.samples[:n])
    rec = StreamingRecogniser(model)
    events = []
    for i, (t, x) in enumerate(zip(s.timestamps[:n], s.samples[:n])):
        if i == s.segments[1].start + 50:
            bad = x.copy()
            bad[3] = np.nan
            with pytest.raises(NonFiniteSampleError, match="NaN"):
                rec.push(t, bad)
        events.extend(rec.push(t, x))
    assert _commands(events) == _commands(clean)


def test_a_gap_resets_spotting_and_discards_the_open_gesture():
    model = small_model()
    s = session(0, 4)
    g = s.segments[2]
    drop = np.arange(g.start + 100, g.start + 130)  # 30 samples lost in the middle of gesture 3
    keep = np.setdiff1d(np.arange(s.segments[4].end + 300), drop)
    stream = StreamingRecogniser(model)
    commands = stream.run(s.timestamps[keep], s.samples[keep])
    gaps = stream.gaps
    assert len(gaps) == 1 and gaps[0].missing_samples == 30 and gaps[0].discarded_segment
    # no command is made of the interrupted gesture's first part; the gestures before and
    # after the gap are still recognised
    assert not any(e.start < s.timestamps[drop[0]] < e.end for e in commands)
    assert any(abs(e.start - s.timestamps[s.segments[3].start]) < 0.2 for e in commands)
    assert sum(e.end <= s.timestamps[drop[0]] for e in commands) >= 2


def test_timestamps_must_increase():
    rec = StreamingRecogniser(small_model())
    rec.push(0.0, np.zeros(6))
    with pytest.raises(TimestampError):
        rec.push(0.0, np.zeros(6))
    with pytest.raises(StreamError, match="6 values"):
        rec.push(0.01, np.zeros(5))


def test_a_stream_at_another_rate_is_refused():
    fast = StreamingRecogniser(small_model())
    fast.push(0.0, np.zeros(6))
    with pytest.raises(SampleRateError, match="400 Hz"):
        fast.push(1 / 400, np.zeros(6))      # a single interval far too short: at once
    slow = StreamingRecogniser(small_model())
    with pytest.raises(SampleRateError, match="~100 Hz.*accepts 136-167 Hz"):
        for i in range(40):
            slow.push(i / 100, np.zeros(6))


# -- defect 5 of issue 14: the gap rule at every rate, jittered timestamps ------------------
def _at_rate(model, rate_hz):
    """The same learned layers, run at ``rate_hz`` (only the stream's clock and filters change)."""
    from sklearn.base import clone

    out = clone(model).set_params(rate_hz=rate_hz)
    out.spotter_, out.lower_, out.upper_, out.info_ = model.spotter_, model.lower_, model.upper_, model.info_
    out.classes_, out.n_channels_ = model.classes_, model.n_channels_
    return out


def _shipped():
    from gestures.imu.pretrained import load_pretrained

    return load_pretrained()


@pytest.mark.parametrize("rate_hz", [100, 120, 150, 200, 333, 500, 1000])
def test_the_gap_rule_counts_exactly_the_dropped_samples_at_every_rate(rate_hz):
    s = session(0, 4)
    n = 500
    rng = np.random.default_rng(rate_hz)
    times = (np.arange(n) + rng.uniform(-0.2, 0.2, n)) / rate_hz   # ±20 % timestamp jitter
    keep = np.setdiff1d(np.arange(n), [100, 250, 251, 400, 401, 402, 403, 404])  # drops of 1, 2, 5
    stream = StreamingRecogniser(_at_rate(_shipped(), rate_hz))
    stream.run(times[keep], s.samples[keep])
    assert [g.missing_samples for g in stream.gaps] == [1, 2, 5]


def test_at_exactly_120_hz_a_120_hz_recogniser_hears_every_command_and_jitter_changes_nothing():
    s = session(0, 4)
    n = 3000
    model = _at_rate(_shipped(), 120)
    exact = StreamingRecogniser(model)
    heard = exact.run(np.arange(n) / 120, s.samples[:n])
    jittered = StreamingRecogniser(model)
    times = (np.arange(n) + np.random.default_rng(5).uniform(-0.2, 0.2, n)) / 120
    assert _commands(jittered.run(times, s.samples[:n])) == _commands(heard)
    assert len(heard) >= 3 and exact.gaps == [] and jittered.gaps == []


def test_a_120_hz_stream_into_a_150_hz_recogniser_is_refused_within_a_fifth_of_a_second():
    stream = StreamingRecogniser(_shipped())
    with pytest.raises(SampleRateError, match="~120 Hz.*trained at 150 Hz") as info:
        for i in range(200):
            stream.push(i / 120, np.zeros(6))
    assert i / 120 <= 0.2 and stream.gaps == [] and "\n" not in str(info.value)


def test_complex_and_text_samples_and_timestamps_are_refused():
    stream = StreamingRecogniser(_shipped())
    with pytest.raises(StreamError, match="complex numbers"):
        stream.push(0.0, np.zeros(6) + 1j)
    with pytest.raises(StreamError, match="6 real numbers"):
        stream.push(0.0, ["a"] * 6)
    with pytest.raises(TimestampError, match="real number of seconds"):
        stream.push("0.0", np.zeros(6))
    assert stream.push(0.0, np.zeros(6)) == []   # nothing was changed by the refusals


def test_two_streams_on_one_model_keep_their_own_context():
    model = small_model()
    a, b = session(0, 4), session(1, 4)
    n = 4000
    alone = [_commands(StreamingRecogniser(model).run(s.timestamps[:n], s.samples[:n])) for s in (a, b)]
    ra, rb = StreamingRecogniser(model), StreamingRecogniser(model)
    ea, eb = [], []
    for i in range(n):  # interleaved, sample by sample
        ea += ra.push(a.timestamps[i], a.samples[i])
        eb += rb.push(b.timestamps[i], b.samples[i])
    assert [_commands(ea), _commands(eb)] == alone and len(alone[0]) >= 3


class _ScriptedSpotter:
    """Frame labels given in advance (the same to the offline and the streaming path)."""

    def __init__(self, labels):
        self.labels = np.asarray(labels, dtype=int)
        self.i = 0

    def predict(self, Y):
        return self.labels[: len(Y)]

    def predict_frame(self, y):
        self.i += 1
        return int(self.labels[self.i - 1])


def test_a_gesture_cut_by_the_network_is_streamed_whole():
    from sklearn.base import clone

    def replace(m, spotter=None, join_gap=None):
        out = clone(m).set_params(join_gap=join_gap)
        out.spotter_, out.lower_, out.upper_, out.info_ = spotter or m.spotter_, m.lower_, m.upper_, m.info_
        out.classes_, out.n_channels_ = m.classes_, m.n_channels_
        return out

    model = small_model()
    s = session(0, 4)
    labels = (s.labels >= 0).astype(int)
    g = max(s.segments, key=lambda seg: seg.end - seg.start)
    assert g.end - g.start > 250
    labels[g.start + 60:g.start + 100] = 0        # the network drops out for 40 frames
    scripted = replace(model, spotter=_ScriptedSpotter(labels), join_gap=60)
    offline = recognise_session(scripted, s.samples)
    assert any(d.segment.start == g.start and d.segment.end == g.end for d in offline)
    scripted.spotter_.i = 0
    events = StreamingRecogniser(scripted).run(s.timestamps, s.samples)
    assert [(e.segment.start, e.segment.end) for e in events] == [(d.segment.start, d.segment.end) for d in offline]
    assert [model.commands.index(e.label) for e in events] == [d.upper for d in offline]
    np.testing.assert_allclose([e.details["posterior"] for e in events], [d.posterior for d in offline], atol=1e-9)
    # without joining, the 60-frame fragment is dropped and the gesture starts 100 frames late
    cut = recognise_session(replace(scripted, spotter=scripted.spotter_, join_gap=0), s.samples)
    assert any(d.segment.start == g.start + 100 for d in cut)


# -- false commands (issue 14): a closed segment must look like a command gesture ----------
@pytest.mark.parametrize("duration, stroke, confidence, reason", [
    (1.2, 1.2, 0.99, "1.0 strokes, fewer than 2"),          # no repeated stroke: a reach, drift
    (40.0, 0.27, 0.99, "40.0 s long, longer than 6 s"),     # continuous waving is not a command
    (2.9, 0.19, 0.30, "confidence 0.30 below 0.5"),         # the upper layer does not favour it
    (1.9, 0.5, 0.99, None),                                 # a command gesture
])
def test_a_segment_is_a_command_only_with_two_strokes_a_gesture_length_and_a_majority(duration, stroke,
                                                                                      confidence, reason):
    assert StreamingRecogniser(_shipped())._rejection(duration, stroke, confidence) == reason


def test_rejection_settings_are_checked():
    with pytest.raises(StreamError, match="min_confidence must lie in"):
        StreamingRecogniser(_shipped(), min_confidence=1.5)
    with pytest.raises(StreamError, match="max_duration_s must be a finite number"):
        StreamingRecogniser(_shipped(), max_duration_s=float("nan"))


def test_a_gesture_cut_into_two_pieces_rejected_alone_is_decided_as_a_whole():
    """Both pieces are long enough not to be fragments, and each alone holds too few strokes."""
    from benchmarks.imu_false_alarms import rejected_segments

    model = small_model()
    s = session(0, 4)
    g = max(s.segments, key=lambda seg: seg.end - seg.start)
    mid = (g.start + g.end) // 2
    assert mid - 10 - g.start >= model.min_length and g.end - (mid + 10) >= model.min_length
    labels = (s.labels >= 0).astype(int)
    labels[mid - 10:mid + 10] = 0                 # the network drops out for 20 frames at a reversal
    pieces_s = [(mid - 10 - g.start) / s.sample_rate_hz, (g.end - mid - 10) / s.sample_rate_hz]

    def stream():
        out = StreamingRecogniser(model)
        out.model = copy.copy(model)
        out.model.spotter_ = _ScriptedSpotter(labels)
        # a piece of the long gesture has too few strokes; the gesture and the others do not
        out._too_few_strokes = lambda duration, stroke_s: min(abs(duration - p) for p in pieces_s) < 3 / s.sample_rate_hz
        return out

    joined = stream()
    events = joined.run(s.timestamps, s.samples)
    assert (g.start, g.end) in [(e.segment.start, e.segment.end) for e in events]
    assert len(joined.rejected) == 1              # the first piece, then continued
    assert joined.rejected[0].continued and rejected_segments(joined) == 0
    mine = next(e for e in events if e.segment.start == g.start)
    assert mine.start == pytest.approx(s.timestamps[g.start]) and mine.latency < 0.2

    apart = stream()
    apart.model.join_gap = 0                      # pieces are not continued: both rejected, the gesture lost
    assert not any(e.segment.start <= mid <= e.segment.end for e in apart.run(s.timestamps, s.samples))
    assert len(apart.rejected) == 2 and rejected_segments(apart) == 2


# -- the piece join's edge cases ------------------------------------------------------------
def _on(*runs):
    """Frame labels from (on, off) run lengths: ``on`` gesture frames, then ``off`` rest frames."""
    return np.concatenate([np.r_[np.ones(on, int), np.zeros(off, int)] for on, off in runs])


def _pattern_stream(labels_from, pattern):
    """A stream whose network sees only ``pattern`` (labels), put at push index ``labels_from``;
    a segment shorter than the whole pattern holds too few strokes, and no command is too unsure."""
    model = small_model()
    labels = np.zeros(20000, dtype=int)
    labels[labels_from:labels_from + len(pattern)] = pattern
    whole = int(np.flatnonzero(pattern).max() + 1)           # the pattern's first to last gesture frame
    out = StreamingRecogniser(model, min_confidence=0.0)
    out.model = copy.copy(model)
    out.model.spotter_ = _ScriptedSpotter(labels)
    out._too_few_strokes = lambda duration, stroke_s: duration * model.rate_hz < whole - 0.5
    return out, whole


def _spans(events):
    return [(e.segment.start, e.segment.end) for e in events]


@pytest.mark.parametrize("extra, joined", [(0, True), (1, False)])
def test_a_piece_is_continued_by_a_segment_opening_exactly_join_gap_frames_after_it_and_no_later(extra, joined):
    from benchmarks.imu_false_alarms import rejected_segments

    s = session(0, 4)
    join_gap = small_model().join_gap
    a = s.segments[3].start
    stream, whole = _pattern_stream(a, _on((150, join_gap + extra), (150, 300)))
    events = stream.run(s.timestamps, s.samples)
    if joined:
        assert _spans(events) == [(a, a + whole)]
        assert [r.continued for r in stream.rejected] == [True]    # the first piece, decided again
        assert rejected_segments(stream) == 0
    else:
        assert events == [] and [r.continued for r in stream.rejected] == [False, False]
        assert rejected_segments(stream) == 2


@pytest.mark.parametrize("gap", [False, True])
def test_no_piece_is_continued_across_a_gap_in_the_stream(gap):
    s = session(0, 4)
    a = s.segments[3].start
    keep = np.arange(len(s.samples))
    if gap:
        keep = np.delete(keep, np.arange(a + 160, a + 165))   # 5 samples lost between the two pieces
    stream, whole = _pattern_stream(a, _on((150, 20), (150, 300)))
    events = stream.run(s.timestamps[keep], s.samples[keep])
    if gap:
        assert len(stream.gaps) == 1 and events == []
        assert [r.continued for r in stream.rejected] == [False, False]
    else:
        assert _spans(events) == [(a, a + whole)]


@pytest.mark.parametrize("reset", [False, True])
def test_no_piece_is_continued_across_a_reset(reset):
    s = session(0, 4)
    a = s.segments[3].start
    stream, whole = _pattern_stream(a, _on((150, 20), (150, 300)))
    cut = a + 160                                             # in the rest between the two pieces
    events = stream.run(s.timestamps[:cut], s.samples[:cut])
    assert events == [] and len(stream.rejected) == 1
    if reset:
        stream.reset()                                        # a new session: frames count from 0 again
    events = stream.run(s.timestamps[cut:], s.samples[cut:])
    if reset:
        assert events == [] and [r.continued for r in stream.rejected] == [False]   # the second piece, alone
    else:
        assert _spans(events) == [(a, a + whole)]


def test_a_piece_continued_through_a_fragment_is_decided_with_the_segment_after_it():
    """Piece, fragment, segment, each gap the longest that joins: the stream must reach back past
    the fragment and both gaps to the piece's end (what the history's second join_gap is for)."""
    model = small_model()
    s = session(0, 4)
    a = s.segments[3].start
    g, fragment = model.join_gap, model.min_length - 1
    stream, whole = _pattern_stream(a, _on((130, g), (fragment, g), (130, 300)))
    events = stream.run(s.timestamps, s.samples)
    assert whole == 130 + g + fragment + g + 130
    assert _spans(events) == [(a, a + whole)]
    assert [r.continued for r in stream.rejected] == [True]
