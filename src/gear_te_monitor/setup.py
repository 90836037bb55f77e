"""Build description of the gear_te_monitor ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gear_te_monitor'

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
        'Transmission-error monitor: TE speed, TSA, moving-average crack localiser and depth estimator, live node and offline diagnosis.'
    ),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        "monitor = gear_te_monitor.monitor_node:main",
        "te_tsa = gear_te_monitor.te_tsa_node:main",
        "diagnoser = gear_te_monitor.diagnoser_node:main",
        "diagnose = gear_te_monitor.diagnose:main",
        "curves = gear_te_monitor.curves_cli:main",
        "estimate_depth = gear_te_monitor.estimate_depth_cli:main",
        "calibrate = gear_te_monitor.calibrate_cli:main",
        "history = gear_te_monitor.history_cli:main",
    ]},
)
