"""
The operating envelope as data: bands of shaft speed to avoid at one backlash and load.

Computed by ``offline.envelope`` (one row of a regime map; the kinds and their precedence are
described there) and written as ``envelope.json``; read here by anything that names the band
nearest an operating point (the monitor's stability status).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .geometry import shaft_speed_from_omega
from .streams import load_json_object

if TYPE_CHECKING:
    from .geometry import GearPairDesign, Scales

SAFE, UNDECIDED, COEXISTING = 'safe', 'undecided', 'coexisting attractors'
KINDS = ('chaotic', 'intermittent', 'quasi-periodic', UNDECIDED, COEXISTING, SAFE)
"""Cell kinds, in the order of precedence (``offline.envelope``)."""


def rpm(omega: ArrayLike, design: GearPairDesign, scales: Scales) -> NDArray[np.float64]:
    """Return the driving shaft's speed (rpm) of nondimensional omega."""
    return 60.0 / (2 * math.pi) * np.asarray(shaft_speed_from_omega(
        np.asarray(omega, float), design, scales))


@dataclass(frozen=True)
class Band:
    """A run of adjacent omega cells of one kind to avoid."""

    kind: str
    omega_low: float           # first cell (nondimensional)
    omega_high: float          # last cell
    rpm_low: float             # driving shaft, rev/min
    rpm_high: float
    cells: int
    attractors: tuple[tuple[str, float], ...]   # (label, basin fraction) of its widest cell

    def contains(self, omega: float) -> bool:
        """Return whether ``omega`` lies between the band's first and last cell."""
        return self.omega_low <= omega <= self.omega_high


@dataclass(frozen=True)
class Envelope:
    """The bands of one backlash and load, and the kind of every cell (``cell_kinds``)."""

    backlash: float                       # half backlash, b_c
    f_m: float                            # mean mesh force, nondimensional
    omegas: NDArray[np.float64]           # (n,) the cells
    cell_kinds: tuple[str, ...]           # (n,) KINDS
    bands: tuple[Band, ...]
    ics: int

    def nearest(self, omega: float) -> Optional[tuple[Band, float]]:
        """
        Return (band, distance in omega) of the band nearest ``omega`` (0 inside one), or None.

        The distance is to the band's nearer edge cell, positive above it and negative below.
        """
        best = None
        for band in self.bands:
            if band.contains(omega):
                return band, 0.0
            d = omega - band.omega_high if omega > band.omega_high else omega - band.omega_low
            if best is None or abs(d) < abs(best[1]):
                best = band, d
        return best


def read_envelope(path: str) -> Envelope:
    """
    Read an Envelope back from ``envelope.json`` (``write_envelope``).

    Raises ValueError naming the file when it is not one (unreadable, not JSON, fields missing).
    """
    try:
        with open(path, encoding='utf-8') as f:
            data = load_json_object(f.read(), max_chars=1 << 24)
        bands = tuple(Band(**{**b, 'attractors': tuple(tuple(a) for a in b['attractors'])})
                      for b in data['bands'])
        return Envelope(float(data['backlash']), float(data['f_m']),
                        np.asarray(data['omegas'], float), tuple(data['cell_kinds']), bands,
                        int(data['ics']))
    except OSError as exc:
        raise ValueError(f'{path}: {exc.strerror or exc}') from None
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f'{path}: not an envelope.json ({type(exc).__name__}: {exc})') from None
