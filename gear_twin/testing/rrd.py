"""Check .rrd files with the Rerun CLI that ships with rerun-sdk (``rerun rrd verify``)."""

from __future__ import annotations

import subprocess
from typing import TYPE_CHECKING, Union

from ..io.rerun_log import cli_binary

if TYPE_CHECKING:
    import os


def assert_valid_rrd(*paths: Union[str, os.PathLike], timeout_s: float = 120.0) -> None:
    """Fail (AssertionError with the CLI's output) unless ``rerun rrd verify`` accepts each."""
    for path in paths:
        out = subprocess.run([cli_binary(), 'rrd', 'verify', str(path)], capture_output=True,
                             text=True, timeout=timeout_s)
        assert out.returncode == 0, f'{path}: {out.stdout}{out.stderr}'
