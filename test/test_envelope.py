"""The operating envelope: bands of a regime-map row, their shaft speeds, distances to chaos."""

import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np

from gear_twin.core.geometry import seed_design, seed_scales
from gear_twin.core.regime import REGIMES
from gear_twin.offline.envelope import COEXISTING, distances_to_chaos, envelope_from_map, \
    SAFE, UNDECIDED
from gear_twin.offline.regime_map import RegimeMap

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = shutil.which('gear-twin') or os.path.join(
    os.path.dirname(sys.executable), 'gear-twin')
P, C = REGIMES.index('periodic'), REGIMES.index('chaotic')


def synthetic_map(rows):
    """Build a RegimeMap from rows of cells: (code, period, settled, second attractor or None)."""
    n_b, n_w, ics = len(rows), len(rows[0]), 2
    regime = np.full((n_b, n_w, ics), -1)
    period = np.zeros((n_b, n_w, ics), int)
    basin = np.zeros((n_b, n_w, ics))
    settled = np.zeros((n_b, n_w, ics), bool)
    for i, row in enumerate(rows):
        for j, (code, n, ok, other) in enumerate(row):
            regime[i, j, 0], period[i, j, 0], settled[i, j, 0] = code, n, ok
            basin[i, j, 0] = 1.0 if other is None else 0.75
            if other is not None:
                regime[i, j, 1], period[i, j, 1], basin[i, j, 1], settled[i, j, 1] = \
                    other[0], other[1], 0.25, True
    return RegimeMap(omegas=np.linspace(2.5, 2.9, n_w), backlashes=np.geomspace(0.5, 2.0, n_b),
                     ics=ics, seed=0, n_attractors=(regime >= 0).sum(axis=2),
                     attractor_regime=regime, attractor_period=period, attractor_basin=basin,
                     attractor_lle=np.zeros(regime.shape), attractor_lle_stderr=np.zeros(
                         regime.shape), attractor_settled=settled,
                     attractor_contact=np.zeros(regime.shape + (3,)))


SAFE_CELL, CHAOS_CELL = (P, 1, True, None), (C, 0, True, None)
ROW = [CHAOS_CELL, CHAOS_CELL, SAFE_CELL, (P, 1, True, (P, 3)), (P, 1, True, (P, 3)),
       SAFE_CELL, (P, 0, False, None), SAFE_CELL, CHAOS_CELL]


def test_bands_are_runs_of_cells_to_avoid_with_their_shaft_speeds():
    rmap = synthetic_map([ROW])
    env = envelope_from_map(rmap, 0, f_m=0.01)
    assert env.cell_kinds[2] == SAFE and env.cell_kinds[6] == UNDECIDED
    assert [(b.kind, b.cells) for b in env.bands] == [
        ('chaotic', 2), (COEXISTING, 2), (UNDECIDED, 1), ('chaotic', 1)]
    coexisting = env.bands[1]
    assert coexisting.attractors == (('period-1', 0.75), ('period-3', 0.25))
    # rpm by hand: the mesh frequency omega omega_n / (2 pi) Hz over teeth_1 teeth per rev
    design = seed_design()
    omega_n = seed_scales(design).omega_n_rad_s
    w = rmap.omegas[3]
    assert math.isclose(coexisting.rpm_low, 60 * w * omega_n / (2 * math.pi) / design.teeth_1)
    band, d = env.nearest(float(rmap.omegas[2]))
    assert band is env.bands[1] and math.isclose(d, rmap.omegas[2] - rmap.omegas[3])
    assert env.nearest(float(rmap.omegas[0]))[1] == 0.0


def test_distances_to_chaos_along_omega_and_backlash():
    rows = [[SAFE_CELL] * 9, list(ROW), [SAFE_CELL] * 4 + [CHAOS_CELL] + [SAFE_CELL] * 4]
    rmap = synthetic_map(rows)
    d = distances_to_chaos(rmap, float(rmap.omegas[4]), float(rmap.backlashes[1]))
    assert math.isclose(d.omega, rmap.omegas[1] - rmap.omegas[4])      # nearer than cell 8
    assert d.rpm < 0
    assert math.isclose(d.backlash, rmap.backlashes[2] - rmap.backlashes[1])
    assert math.isclose(d.backlash_um, d.backlash * seed_scales().b_c_m * 1e6)
    none = distances_to_chaos(rmap, float(rmap.omegas[2]), float(rmap.backlashes[0]))
    assert none.omega is None and none.rpm is None and none.backlash is None


def test_gear_twin_envelope_writes_its_table_and_figure(tmp_path):
    proc = subprocess.run(
        [GEAR_TWIN, 'envelope', '--omega', '2.5', '2.9', '--points', '5', '--ics', '2',
         '--transient', '200', '--periods', '60', '--workers', '1', '--no-progress', '--out',
         str(tmp_path)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert 'operating envelope at backlash 1 b_c' in proc.stdout
    saved = json.loads((tmp_path / 'envelope.json').read_text())
    assert len(saved['cell_kinds']) == 5
    assert (tmp_path / 'envelope.png').stat().st_size > 0
    bad = subprocess.run([GEAR_TWIN, 'envelope', '--points', '1'], capture_output=True,
                         text=True, timeout=120, cwd=ROOT)
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr
