"""ament_python package `piston_vib_ros`: installs `piston_vib_core` and `piston_vib_ros`.

Runtime dependencies (rclpy, message packages, numpy, scipy, mcap) are declared in package.xml
for rosdep; they are deliberately not in install_requires, so a colcon build on a system ROS
install never pulls PyPI rclpy over it. The virtualenv's pins live in requirements/.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "piston_vib_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["piston_vib_core", "piston_vib_core.*", "piston_vib_ros", "piston_vib_ros.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/views", glob("views/*.json") + glob("views/*.xml") + glob("views/*.rviz")),
    ],
    package_data={"piston_vib_core": ["presets/*.yaml", "py.typed"]},
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="piston_vib developers",
    maintainer_email="piston-vib@example.com",
    description="Real-time and offline piston primary/secondary motion with squeeze-film damping.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "piston-vib = piston_vib_ros.cli:main",
            "piston_dynamics_node = piston_vib_ros.nodes.dynamics_node:main",
            "bench_simulator_node = piston_vib_ros.nodes.bench_simulator_node:main",
        ],
    },
)
