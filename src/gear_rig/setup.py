"""Build description of the gear_rig ament_python package."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gear_rig'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['py.typed', 'rigs/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/rigs', glob('gear_rig/rigs/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gear rig monitor team',
    maintainer_email='rig-monitor@example.com',
    description=(
        "The rig description (YAML schema, validation) and the gear pair geometry derived from it; ROS-free."
    ),
    license='Apache-2.0',
)
