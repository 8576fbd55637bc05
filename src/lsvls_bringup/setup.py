import glob
import os

from setuptools import find_packages, setup

package_name = 'lsvls_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages',
         ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'params'), glob.glob('params/*.yaml')),
        (os.path.join('share', package_name, 'launch'), glob.glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='LSVLS maintainers',
    maintainer_email='maintainers@lsvls.invalid',
    description=(
        'Bring-up of the whole LSVLS graph, rosbag2 recording and replay, offline'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'lsvls = lsvls_bringup.main:main',
            'recorder = lsvls_bringup.recorder_node:main',
            'player = lsvls_bringup.player_node:main',
            'report = lsvls_bringup.report:main',
            'offline = lsvls_bringup.offline:main',
            'visualization = lsvls_bringup.visualization_node:main',
            'container = lsvls_bringup.container:main',
        ],
    },
)
