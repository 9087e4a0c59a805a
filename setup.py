"""ament_python build of collidability_ros (also a plain pip-installable package)."""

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
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/urdf', glob('collidability_ros/description/*.urdf')),
    ],
    package_data={package_name: ['description/*.urdf']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='collidability_ros maintainers',
    maintainer_email='maintainers@collidability-ros.invalid',
    description='Obstacle avoidance for redundant arms with the collidability measure.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'obstacle_tracker = collidability_ros.nodes.obstacle_tracker:main',
            'redundancy_controller = collidability_ros.nodes.redundancy_controller:main',
            'simulated_plant = collidability_ros.nodes.simulated_plant:main',
            'recorder = collidability_ros.nodes.recorder:main',
            'replay = collidability_ros.nodes.replay:main',
            'collidability_sim = collidability_ros.cli.sim:main',
            'collidability_report = collidability_ros.cli.report:main',
            'collidability_sweep = collidability_ros.cli.sweep:main',
        ],
    },
)
