from setuptools import find_packages, setup

package_name = 'simdat_supervisor'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'sweep/*.yaml', 'dataset/suites/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SimDAT-AV developers',
    maintainer_email='dev@simdat-av.invalid',
    description=('SimDAT-AV supervisor: clock authority, lockstep barrier, forensic CAN bus, '
                 'recorder, CLI.'),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'supervisor = simdat_supervisor.ros.supervisor_node:main',
            'bus = simdat_supervisor.ros.bus_node:main',
            'ecu = simdat_supervisor.ros.ecu_node:main',
            'simdat = simdat_supervisor.cli:main',
        ],
    },
)
