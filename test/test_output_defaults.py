"""The offline commands' default outputs go to an ignored folder, never into committed results."""

import pathlib

import pytest

from gear_twin.cli.commands import build_parser

ROOT = pathlib.Path(__file__).resolve().parent.parent


def _ignored_folders():
    lines = (ROOT / '.gitignore').read_text(encoding='utf-8').splitlines()
    return {line.strip().rstrip('/') for line in lines if line.strip().endswith('/')}


@pytest.mark.parametrize('argv, option', [(['calibrate'], 'results'), (['reproduce'], 'out'),
                                          (['map'], 'out')])
def test_default_output_is_in_an_ignored_folder(argv, option):
    default = pathlib.PurePosixPath(getattr(build_parser().parse_args(argv), option))
    assert not default.is_absolute()
    assert default.parts[0] in _ignored_folders(), (
        f'gear-twin {argv[0]} writes to {default} by default: inside the committed tree '
        '(a run would append to or overwrite committed results)')
