
from setuptools import find_packages, setup

package_name = 'triangulation'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages',
         ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='LSVLS maintainers',
    maintainer_email='maintainers@lsvls.invalid',
    description=(
        'Time synchronisation of free-running IR cameras and multi-view triangulation of'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'frame_sync = triangulation.frame_sync_node:main',
            'triangulator = triangulation.triangulation_node:main'
        ],
    },
)
