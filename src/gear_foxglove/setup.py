"""Build description of the gear_foxglove ament_python package."""


from setuptools import find_packages, setup

PACKAGE = 'gear_foxglove'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),

    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Gear rig monitor team',
    maintainer_email='rig-monitor@example.com',
    description=(
        'Foxglove WebSocket bridge (foxglove-sdk) serving the gear rig monitor\'s topics and '
        '/diagnostics with their ros2msg schemas.'
    ),
    license='Apache-2.0',
    # The `foxglove` executable is installed by gear_dashboard (the contract's package for it).
)
