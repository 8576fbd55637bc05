
from setuptools import find_packages, setup

package_name = 'camera_scheduler'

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
        'Self-configuring sleep/wake control of the IR camera network from the EKF'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'camera_scheduler = camera_scheduler.scheduler_node:main'
        ],
    },
)
