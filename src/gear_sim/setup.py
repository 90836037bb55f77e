"""Build description of the gear_sim ament_python package."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gear_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['py.typed']},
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
        "The paper's helical gear model (potential-energy mesh stiffness with a root crack, 6-DOF dynamics, synthetic encoders) and the sim node."
    ),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        "sim = gear_sim.sim_node:main",
        "make_bag = gear_sim.make_bag:main",
    ]},
)
