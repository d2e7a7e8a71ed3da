"""
The source study's published results (seed-model.md), as data, and how a result is compared.

Labels: 'period-n', 'chaos', 'intermittent' (published); the project's (regime, period) maps to
the same labels through ``label``. Intervals are [start, end) in the swept parameter.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Study:
    """One published sweep: the swept parameter, the fixed one, intervals and sample points."""

    name: str
    parameter: str                 # 'omega' or 'backlash'
    fixed: dict                    # the other parameter's value
    start: float
    stop: float
    intervals: tuple               # ((start, end, label), ...)
    samples: tuple                 # ((value, label), ...)

    def label_at(self, value):
        """Return the published label at ``value`` (None outside the study's range)."""
        for lo, hi, lab in self.intervals:
            if lo <= value < hi or (hi == self.stop and value == hi):
                return lab
        return None

    @property
    def boundaries(self):
        """Return the internal boundaries as (value, label below, label above)."""
        return tuple((a[1], a[2], b[2]) for a, b in zip(self.intervals, self.intervals[1:]))


FREQUENCY_STUDY = Study(
    name='frequency', parameter='omega', fixed={'backlash': 1.0}, start=2.2, stop=3.1,
    intervals=((2.2, 2.35, 'period-1'), (2.35, 2.54, 'chaos'), (2.54, 2.645, 'period-4'),
               (2.645, 2.72, 'period-2'), (2.72, 3.1, 'period-1')),
    samples=((2.3, 'period-1'), (2.52, 'chaos'), (2.57, 'period-4'), (3.0, 'period-1')))

BACKLASH_STUDY = Study(
    name='backlash', parameter='backlash', fixed={'omega': 2.3}, start=0.06, stop=0.075,
    intervals=((0.06, 0.06125, 'period-1'), (0.06125, 0.064, 'chaos'),
               (0.064, 0.07245, 'period-4'), (0.07245, 0.075, 'intermittent')),
    samples=((0.059, 'period-1'), (0.063, 'chaos'), (0.07, 'period-4'),
             (0.073, 'intermittent')))

STUDIES = (FREQUENCY_STUDY, BACKLASH_STUDY)


def label(regime, period):
    """Map the project's (regime, period) to a published label."""
    if regime == 'periodic':
        return f'period-{period}' if period else 'periodic (long)'
    return {'chaotic': 'chaos'}.get(regime, regime)


def agreement(predicted, published):
    """1 for the same label, 0.5 for chaos vs intermittent chaos, else 0."""
    if predicted == published:
        return 1.0
    if {predicted, published} == {'chaos', 'intermittent'}:
        return 0.5
    return 0.0
