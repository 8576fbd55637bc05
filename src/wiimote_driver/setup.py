
from setuptools import find_packages, setup

package_name = 'wiimote_driver'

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
        'Nintendo Wiimote IR camera driver node: publishes IR blob pixels, CameraInfo'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wiimote_driver = wiimote_driver.driver_node:main',
            'wiimote_multi_driver = wiimote_driver.multi_driver:main',
        ],
    },
)
