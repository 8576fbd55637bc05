
from setuptools import find_packages, setup

package_name = 'lsvls_ros'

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
        'Thin ROS 2 glue shared by the LSVLS nodes: QoS profiles, parameter declaration'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [

        ],
    },
)
