"""
The README's commands and paths exist, and it stays short.

Checked: every ``gear-twin`` subcommand and option it names, every ``ros2 run`` executable and
launch file, every repository path.

Fast: each named subcommand is asked for ``--help`` only (through ``./run``, as a user types it);
nothing heavy runs.
"""

from concurrent.futures import ThreadPoolExecutor
import pathlib
import re
import shlex
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = ROOT / 'README.md'
MAX_LINES = 250
NOT_IN_A_CLONE = {'.git', '.venv', '.cache', '.pytest_cache', 'out', 'build', 'install', 'log'}
"""Top-level names that a fresh clone does not have (ignored or made by a run)."""


def _text():
    return README.read_text(encoding='utf-8')


def shell_commands(text):
    """
    Return the commands of the fenced ``bash`` / ``sh`` blocks of ``text``, one string each.

    Comments are dropped and backslash continuations joined.
    """
    commands = []
    for block in re.findall(r'^```(?:bash|sh|shell)\n(.*?)^```', text, re.M | re.S):
        for line in block.replace('\\\n', ' ').splitlines():
            words = shlex.split(line, comments=True)
            if words:
                commands.append(words)
    return commands


def inline_code(text):
    """Return the inline code spans of ``text`` outside fenced blocks."""
    prose = re.sub(r'^```.*?^```', '', text, flags=re.M | re.S)
    return re.findall(r'`([^`\n]+)`', prose)


def gear_twin_uses(commands):
    """Return {subcommand: options used with it} for every ``gear-twin SUBCOMMAND`` command."""
    uses = {}
    for words in commands:
        for i, word in enumerate(words[:-1]):
            if word == 'gear-twin':
                options = uses.setdefault(words[i + 1], set())
                for w in words[i + 2:]:
                    if w == '--ros-args':      # the rest is ROS's, not the subcommand's
                        break
                    if w.startswith('--'):
                        options.add(w.split('=', 1)[0])
    return uses


def repository_paths(text):
    """Return the repository paths named in ``text``: links, code spans and command words."""
    words = [w for c in shell_commands(text) for w in c]
    words += [w for span in inline_code(text) for w in span.split()]
    words += re.findall(r'\]\(([^)#\s]+)', text)
    tops = {p.name for p in ROOT.iterdir()} - NOT_IN_A_CLONE
    found = set()
    for word in words:
        word = word.strip('.,;:()[]\'"')
        first = word.split('/', 1)[0]
        if first in tops and ('/' in word or (ROOT / word).is_file()):
            found.add(word)
    return sorted(found)


def _help(subcommand):
    proc = subprocess.run(['./run', 'gear-twin', subcommand, '--help'], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    return subcommand, proc.returncode, proc.stdout + proc.stderr


def test_the_readme_is_short():
    lines = _text().count('\n')
    assert lines <= MAX_LINES, f'README.md has {lines} lines (at most {MAX_LINES})'


def test_the_extraction_finds_the_quick_start():
    commands = shell_commands(_text())
    assert ['./run', 'test'] in commands
    assert 'replay' in gear_twin_uses(commands)


def test_every_gear_twin_subcommand_and_option_exists():
    text = _text()
    uses = gear_twin_uses(shell_commands(text))
    for span in inline_code(text):
        uses.update({s: uses.get(s, set()) for s in re.findall(r'gear-twin ([a-z][a-z-]*)', span)})
    assert uses
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(_help, sorted(uses)))
    for subcommand, status, output in answers:
        assert status == 0, f'gear-twin {subcommand} --help: exit {status}\n{output}'
        missing = sorted(o for o in uses[subcommand] if o not in output)
        assert not missing, f'gear-twin {subcommand} has no option {missing}'


def test_every_ros2_executable_and_launch_file_exists():
    commands = shell_commands(_text())
    runs = {w[3] for w in commands if w[:3] == ['ros2', 'run', 'gear_twin'] and len(w) > 3}
    launches = {w[3] for w in commands if w[:3] == ['ros2', 'launch', 'gear_twin']}
    assert runs and launches
    for name in runs:
        assert (ROOT / 'scripts' / name).is_file(), f'ros2 run gear_twin {name}: no such script'
    for name in launches:
        assert (ROOT / 'launch' / name).is_file(), f'ros2 launch gear_twin {name}: no such file'


@pytest.mark.parametrize('path', repository_paths(README.read_text(encoding='utf-8')))
def test_every_path_exists(path):
    assert (ROOT / path).exists(), f'README.md names {path}, which does not exist'
