from glob import glob

from setuptools import find_packages, setup

package_name = 'glider_estimator'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Glider ROS maintainers',
    maintainer_email='maintainers@glider-ros.org',
    description=(
        'State observer for the underwater glider: fuses the sensor topics into an '
        'estimate of the full glider state.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'observer = glider_estimator.observer_node:main',
            'flight_observer = glider_estimator.flight_observer_node:main',
            'calibrate_flight = glider_estimator.flight_calibrate:main',
        ],
    },
)
