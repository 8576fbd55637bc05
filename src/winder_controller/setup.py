
from setuptools import find_packages, setup

package_name = 'winder_controller'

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
        'Route-following controller for the filament winder and a kinematic winder'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'winder_controller = winder_controller.controller_node:main',
            'winder_sim = winder_controller.winder_sim_node:main'
        ],
    },
)
