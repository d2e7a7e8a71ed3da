"""Check .rrd files with the Rerun CLI that ships with rerun-sdk (``rerun rrd verify``)."""

import subprocess

from ..io.rerun_log import cli_binary


def assert_valid_rrd(*paths, timeout_s=120.0):
    """Fail (AssertionError with the CLI's output) unless ``rerun rrd verify`` accepts each."""
    for path in paths:
        out = subprocess.run([cli_binary(), 'rrd', 'verify', str(path)], capture_output=True,
                             text=True, timeout=timeout_s)
        assert out.returncode == 0, f'{path}: {out.stdout}{out.stderr}'
