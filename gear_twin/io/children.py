"""
Child processes that end with their parent: Linux's parent-death signal.

A supervisor (``gear-twin fleet``) and the viz node's Rerun viewer start children in sessions
of their own, so that a terminal's Ctrl-C reaches the parent only and the parent stops them in
order. A parent killed outright (SIGKILL, the OOM killer) cannot stop them; with
``die_with_parent`` as the child's ``preexec_fn`` the kernel sends it SIGTERM then, which every
gear_twin node handles like a Ctrl-C (the recorder closes its file).
"""

from __future__ import annotations

import ctypes
import signal

PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """In a child between fork and exec: receive ``sig`` when the parent dies (no-op off Linux)."""
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig))
    except (OSError, AttributeError):
        pass
