"""Build description of the gear_dashboard ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gear_dashboard'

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
    description='Live browser dashboard of the gear rig monitor (Bokeh server, no internet).',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        "dashboard = gear_dashboard.dashboard_node:main",
        # The Foxglove WebSocket bridge lives in gear_foxglove; the contract installs it here.
        "foxglove = gear_foxglove.foxglove_node:main",
    ]},
)
