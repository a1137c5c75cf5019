"""ament_python packaging of singular_filter (also installable with plain ``pip``)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'singular_filter'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, f'{PACKAGE}.*']),
    package_data={f'{PACKAGE}.core.models': ['*.urdf']},
    include_package_data=True,
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', sorted(glob('config/*.yaml') + glob('config/*.xml'))),
        (f'share/{PACKAGE}/config/limits', sorted(glob('config/limits/*.yaml'))),
        (f'share/{PACKAGE}/launch', sorted(glob('launch/*.launch.py'))),
        (f'share/{PACKAGE}/models', sorted(glob(f'{PACKAGE}/core/models/*.urdf'))),
    ],
    # rclpy and the message packages are deliberately absent: on a ROS machine they come
    # from the ROS installation (package.xml / rosdep), in a plain venv from the
    # ros-jazzy-* wheels that scripts/setup_env.sh installs.
    install_requires=['setuptools', 'numpy', 'scipy', 'pin', 'matplotlib', 'PyYAML'],
    zip_safe=False,
    maintainer='singular_filter maintainers',
    maintainer_email='maintainer@example.com',
    description=(
        'Teleoperate a robot arm through kinematic singularities (Maciejewski & Klein 1988).'
    ),
    license='Apache-2.0',
    python_requires='>=3.10',
    tests_require=['pytest', 'hypothesis'],
    entry_points={
        'console_scripts': [
            f'filter_node = {PACKAGE}.ros.entry:filter_node',
            f'simulator_node = {PACKAGE}.ros.entry:simulator_node',
            f'scripted_teleop = {PACKAGE}.ros.entry:scripted_teleop',
            f'singular_filter_demo = {PACKAGE}.tools.demo:main',
            f'reproduce_paper = {PACKAGE}.tools.reproduction.cli:main',
        ],
    },
)
