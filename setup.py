from glob import glob

from setuptools import find_packages, setup

package_name = 'wmr_adp_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # glob() returns [] for an empty folder; setuptools accepts an empty file list.
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/config/scenarios', sorted(glob('config/scenarios/*.yaml'))),
        ('share/' + package_name + '/config/foxglove', sorted(glob('config/foxglove/*.json'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.py'))),
        # The robot description (DESIGN 18): URDF, ros2_control controllers, RViz view.
        ('share/' + package_name + '/description/urdf', sorted(glob('description/urdf/*.urdf'))),
        ('share/' + package_name + '/description/config',
         sorted(glob('description/config/*.yaml'))),
        ('share/' + package_name + '/rviz', sorted(glob('rviz/*.rviz'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='wmr_adp_control developers',
    maintainer_email='dev@wmr-adp-control.org',
    description=(
        'Disturbance observer + single-critic ADP trajectory tracking for a wheeled '
        'mobile robot with slip (ROS 2 Jazzy).'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'plant = wmr_sim.plant_node:main',
            'plant_mujoco = wmr_sim.plant_node:main_mujoco',
            'trajectory = wmr_adp_control.ros.trajectory_node:main',
            'controller = wmr_adp_control.ros.controller_node:main',
            'recorder = wmr_adp_control.ros.recorder_node:main',
            'estimator = wmr_adp_control.ros.estimator_node:main',
            'viewer = wmr_adp_control.ros.viewer_node:main',
            'composed = wmr_adp_control.tools.composed:main',
            'demo = wmr_adp_control.tools.demo.cli:main',
            'report = wmr_adp_control.tools.report.cli:main',
            'simulate = wmr_adp_control.tools.simulate:main',
            'bench = wmr_adp_control.tools.bench.cli:main',
            'sweep = wmr_adp_control.tools.sweep.cli:main',
        ],
    },
)
