from setuptools import find_packages, setup

package_name = 'simdat_ids'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'config/*.yaml', 'config/*.json',
                                 'config/scenarios/*.yaml', 'config/scenarios/train/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SimDAT-AV developers',
    maintainer_email='dev@simdat-av.invalid',
    description='SimDAT-AV attack injection, physics-aware IDS node and offline evaluation.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'ids = simdat_ids.ros.ids_node:main',
            'attacker = simdat_ids.ros.attacker_node:main',
        ],
        # Plug-in detectors (simdat_ids/plugins/interface.py); third parties add their own.
        'simdat.ids': [
            'rules = simdat_ids.plugins.rules_detector:RulesDetector',
            'interval = simdat_ids.baselines.interval:IntervalDetector',
            'entropy = simdat_ids.baselines.entropy:EntropyDetector',
        ],
    },
)
