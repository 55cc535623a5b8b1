from glob import glob

from setuptools import find_packages, setup

package_name = 'glider_dynamics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['vehicles/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('glider_dynamics/vehicles/*.yaml')),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'pyyaml'],
    zip_safe=True,
    maintainer='Glider ROS maintainers',
    maintainer_email='maintainers@glider-ros.org',
    description='ROS-free underwater glider model (Leonard and Graver, 2001).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'glider_design = glider_dynamics.cli:main',
        ],
    },
)
