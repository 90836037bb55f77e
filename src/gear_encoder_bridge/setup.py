"""Build description of the gear_encoder_bridge ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gear_encoder_bridge'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),

    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*.yaml'))),

    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gear rig monitor team',
    maintainer_email='rig-monitor@example.com',
    description=(
        'Encoder sources of the gear rig monitor: replay of recordings (rosbag2, mcap, DAQ files) and live counter devices (UDP, serial).'
    ),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'replay = gear_encoder_bridge.replay_node:main',
        'live = gear_encoder_bridge.live_node:main',
    ]},
)
