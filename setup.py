"""ament_python build of collidability_ros (also a plain pip-installable package).

Runtime dependencies: the names of requirements.txt with minimum versions (the tested pins are
in constraints.txt; test/test_packaging.py keeps the two lists the same). A ROS 2 install gets
the same packages through package.xml and rosdep, except the pip-only ones noted there.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = 'collidability_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.srdf')),
        ('share/' + package_name + '/urdf', glob('collidability_ros/description/*.urdf')),
        # Next to the node executables, so that `ros2 run collidability_ros run_nodes.sh` works.
        ('lib/' + package_name, ['scripts/run_nodes.sh']),
    ],
    package_data={package_name: ['description/*.urdf']},
    python_requires='>=3.10',
    install_requires=[
        'numpy>=1.26',
        'pin>=4.1',  # Pinocchio with coal (collision geometry) and the example robots' loaders
        'numba>=0.59',
        'PyYAML>=6.0',
        'matplotlib>=3.8',
        'pillow>=10.0',
        'cyclonedds>=0.10.5',  # the standalone DDS runtime (used when rclpy is absent)
        'mcap>=1.1',
        'rosbags>=0.10',
        'example-robot-data>=4.1',
        'daqp>=0.6',  # the safety filter's QP solver
    ],
    extras_require={
        'test': ['pytest>=8.0', 'hypothesis>=6.100', 'proxsuite>=0.6'],
        # collidability_sweep --scheduler tcp://HOST:PORT (dask.distributed)
        'dask': ['dask[distributed]>=2024.1'],
    },
    zip_safe=True,
    maintainer='collidability_ros maintainers',
    maintainer_email='maintainers@collidability-ros.invalid',
    description='Obstacle avoidance for redundant arms with the collidability measure.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'obstacle_tracker = collidability_ros.nodes.obstacle_tracker:main',
            'redundancy_controller = collidability_ros.nodes.redundancy_controller:main',
            'simulated_plant = collidability_ros.nodes.simulated_plant:main',
            'recorder = collidability_ros.nodes.recorder:main',
            'replay = collidability_ros.nodes.replay:main',
            'target_sequencer = collidability_ros.nodes.target_sequencer:main',
            'collidability_system = collidability_ros.nodes.system:main',
            'twist_keyboard = collidability_ros.cli.twist_keyboard:main',
            'collidability_sim = collidability_ros.cli.sim:main',
            'collidability_report = collidability_ros.cli.report:main',
            'collidability_sweep = collidability_ros.cli.sweep:main',
            'collidability_check = collidability_ros.cli.check:main',
        ],
    },
)
