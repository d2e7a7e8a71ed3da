"""
``cached_njit``: numba's ``njit(cache=True)`` with the cache keyed on this package's sources.

numba checks a cached function's freshness against the file that defines it only (a documented
limitation of its cache: https://github.com/numba/numba/issues/1833), and the kernels here
inline functions from the package's other files and constants from ``core.params``: edited or
updated there, an entry point would go on running its old compiled code. Every cached kernel of
the package is therefore keyed on the content of all of these files together
(``SOURCE_DIGEST``).
"""

import hashlib
import pathlib

import numba as nb

_HERE = pathlib.Path(__file__).resolve().parent
_SOURCES = sorted(_HERE.glob('*.py')) + [_HERE.parent / 'params.py']
SOURCE_DIGEST = hashlib.sha256(b''.join(p.read_bytes() for p in _SOURCES
                                        if p.is_file())).hexdigest()
"""SHA-256 of the package's modules and ``core/params.py``, in that order (hex; files that are
not on disk, as in a zip, are left out)."""


def cached_njit(**options):
    """
    Return a decorator: ``numba.njit(cache=True, **options)``, stamped with ``SOURCE_DIGEST``.

    The stamp is added to numba's own (the defining file's) in the cache index, so a change in
    any of the package's files makes numba recompile instead of loading the old code. numba has
    no public hook for this (its index keeps the stamp in ``_cache._cache_file``); where that
    attribute is missing the function is cached as numba does by default.
    """
    def decorate(func):
        dispatcher = nb.njit(cache=True, **options)(func)
        index = getattr(getattr(dispatcher, '_cache', None), '_cache_file', None)
        if index is not None and hasattr(index, '_source_stamp'):
            index._source_stamp = (index._source_stamp, SOURCE_DIGEST)
        return dispatcher
    return decorate
