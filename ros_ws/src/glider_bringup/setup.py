from setuptools import find_packages, setup

package_name = 'glider_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/fastdds.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Glider ROS maintainers',
    maintainer_email='maintainers@glider-ros.org',
    description=(
        'Bring-up of the glider node graph: launcher, composition of nodes in one process, '
        'the demo and the plots of a bag.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'launch = glider_bringup.launcher:main',
            'compose = glider_bringup.compose:main',
            'demo = glider_bringup.demo:main',
            'plot_bag = glider_bringup.plot_bag:main',
            'plot_plan_view = glider_bringup.plot_plan_view:main',
            'live_view_figure = glider_bringup.live_view_figure:main',
            'real_flight = glider_bringup.real_flight:main',
            'speed_through_water = glider_bringup.speed_through_water:main',
        ],
    },
)
