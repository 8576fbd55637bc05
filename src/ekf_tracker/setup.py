
from setuptools import find_packages, setup

package_name = 'ekf_tracker'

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
        '16-state constant-jerk extended Kalman filter publishing the winder odometry on'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ekf_tracker = ekf_tracker.ekf_node:main'
        ],
    },
)
