from glob import glob

from setuptools import find_packages, setup

package_name = 'glider_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/campaigns', glob('campaigns/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Glider ROS maintainers',
    maintainer_email='maintainers@glider-ros.org',
    description=(
        'Simulator of the Leonard and Graver (2001) underwater glider: integrates the '
        'glider_dynamics model and publishes ground truth and noisy sensor readings.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'simulator = glider_sim.simulator_node:main',
            'monitor = glider_sim.monitor_node:main',
        ],
    },
)
