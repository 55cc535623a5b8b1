from glob import glob

from setuptools import find_packages, setup

package_name = 'glider_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/plans', glob('plans/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Glider ROS maintainers',
    maintainer_email='maintainers@glider-ros.org',
    description=(
        'Glide-path controller for the underwater glider: regulates the estimated state '
        'to a commanded steady glide path.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = glider_control.controller_node:main',
            'mission = glider_control.mission_node:main',
        ],
    },
)
