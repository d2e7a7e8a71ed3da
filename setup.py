"""ament_python package gear_twin; also pip-installable (console script gear-twin)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'gear_twin'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        # The executables of `ros2 run gear_twin NAME`, in <prefix>/lib/gear_twin (not on PATH:
        # a pip install puts only `gear-twin` there).
        ('lib/' + package_name, sorted(glob('scripts/*'))),
    ],
    install_requires=['setuptools', 'numpy', 'numba', 'scipy>=1.13', 'matplotlib', 'tqdm', 'mcap',
                      'mcap-ros2-support', 'rosbags', 'zstandard', 'pyyaml', 'rerun-sdk', 'dask',
                      'distributed'],
    zip_safe=True,
    maintainer='gear_twin developers',
    maintainer_email='gear-twin@users.noreply.github.com',
    description='Digital twin of a spur-gear pair that watches for nonlinear and chaotic motion.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': ['gear-twin = gear_twin.cli:main']},
)
