"""Build description of the gear_io ament_python package."""
from setuptools import find_packages, setup

PACKAGE = 'gear_io'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gear rig monitor team',
    maintainer_email='rig-monitor@example.com',
    description=(
        "ROS-free encoder data I/O: recordings read and written (rosbag2, mcap, DAQ files) and the counter device frame format with its emulator."
    ),
    license='Apache-2.0',
)
