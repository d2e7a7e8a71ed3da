"""
Offline re-analysis speed: ``gear-twin replay`` on the sample logs in bags/, in x real time.

Run: ./run python bench/bench_replay.py [LOG ...]
x real time = the recording's wall-clock span / the time the re-analysis took (reading,
decoding with mcap_ros2, windows, classification; the kernels already compiled). Best of 3 per
log.
Goal: >= 100x.
"""

import glob
import os
import sys

from gear_twin.offline.reanalyse import replay

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(paths):
    paths = paths or sorted(glob.glob(os.path.join(ROOT, 'bags', '*')))
    replay(paths[0])                               # compile / load the kernels
    factors = []
    for path in paths:
        best = min((replay(path) for _ in range(3)), key=lambda r: r.wall_seconds)
        factor = best.log_seconds / best.wall_seconds
        factors.append(factor)
        print(f'{os.path.basename(path)}: {best.report.messages} messages, {best.state_rows} '
              f'state rows, {best.windows} windows, {best.log_seconds:.1f} s recorded, analysed '
              f'in {best.wall_seconds:.3f} s = {factor:.0f}x real time')
        if not best.report.ok:
            print(f'  warning: {best.report}')
    print(f'ratio: re-analysis speed {min(factors):.0f}x to {max(factors):.0f}x real time '
          '(goal >= 100x)')


if __name__ == '__main__':
    main(sys.argv[1:])
