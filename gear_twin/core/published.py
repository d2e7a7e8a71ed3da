"""
The source study's published results (seed-model.md), as data, and how a result is compared.

Labels: 'period-n', 'chaos', 'intermittent' (published); the project's (regime, period) maps to
the same labels through ``label``. Intervals are [start, end) in the swept parameter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional


@dataclass(frozen=True)
class Study:
    """One published sweep: the swept parameter, the fixed one, intervals and sample points."""

    name: str
    parameter: str                 # 'omega' or 'backlash'
    fixed: dict[str, float]        # the other parameter's value
    start: float
    stop: float
    intervals: tuple[tuple[float, float, str], ...]     # ((start, end, label), ...)
    samples: tuple[tuple[float, str], ...]              # ((value, label), ...)

    def label_at(self, value: float) -> Optional[str]:
        """Return the published label at ``value`` of the swept parameter (None outside)."""
        for lo, hi, lab in self.intervals:
            if lo <= value < hi or (hi == self.stop and value == hi):
                return lab
        return None

    @property
    def boundaries(self) -> tuple[tuple[float, str, str], ...]:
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


def label(regime: str, period: Optional[int]) -> str:
    """
    Map the project's (regime, period) to a published label.

    Parameters
    ----------
    regime : str
        One of ``regime.REGIMES``.
    period : int or None
        The period n of a period-n orbit, in forcing periods.

    Returns
    -------
    str
        'period-n', 'periodic (long)' without a period, 'chaos', or the regime's own name.

    Examples
    --------
    >>> label('periodic', 4), label('chaotic', None)
    ('period-4', 'chaos')

    """
    if regime == 'periodic':
        return f'period-{period}' if period else 'periodic (long)'
    return {'chaotic': 'chaos'}.get(regime, regime)


def agreement(predicted: str, published: str) -> float:
    """Return 1 for the same label, 0.5 for chaos vs intermittent chaos, else 0."""
    if predicted == published:
        return 1.0
    if {predicted, published} == {'chaos', 'intermittent'}:
        return 0.5
    return 0.0
