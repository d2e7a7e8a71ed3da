"""Shared test set-up: make numba's cache writable and headless plotting."""

import os

os.environ.setdefault('NUMBA_CACHE_DIR', os.path.join(os.path.dirname(__file__), '..', '.cache',
                                                      'numba'))
os.environ.setdefault('MPLBACKEND', 'Agg')
