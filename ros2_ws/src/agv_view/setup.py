from glob import glob

from setuptools import find_packages, setup

package_name = 'agv_view'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='AGV stack maintainers',
    maintainer_email='agv-stack@example.org',
    description='See package.xml.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'foxglove_view = agv_view.foxglove_view_node:main',
        ],
    },
)
