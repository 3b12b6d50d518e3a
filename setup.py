"""ament_python package set-up (ros2/examples minimal_publisher layout)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "cryocooler_ros"
HERE = Path(__file__).resolve().parent


def _data_files() -> list[tuple[str, list[str]]]:
    """Install package.xml, the ament index marker and every file under config/ into share/<pkg>."""
    files = [
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ]
    by_dir: dict[str, list[str]] = {}
    for path in sorted((HERE / "config").rglob("*")):
        if path.is_file():
            rel = path.relative_to(HERE)
            by_dir.setdefault(f"share/{PACKAGE}/{rel.parent}", []).append(str(rel))
    files.extend(by_dir.items())
    return files


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=_data_files(),
    # Run-time dependencies come from ROS (package.xml) or requirements.txt, never from pip here, so that
    # `colcon build` on a real ROS install cannot replace the system's rclpy.
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cryocooler_ros maintainers",
    maintainer_email="cryocooler-ros@example.com",
    description="Stirling cryocooler control-electronics emulator for ROS 2",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "plant_simulator = cryocooler_ros.nodes.plant_simulator:main",
            "controller = cryocooler_ros.nodes.controller:main",
            "tctm_gateway = cryocooler_ros.nodes.tctm_gateway:main",
            "load_injector = cryocooler_ros.nodes.load_injector:main",
            "cryocooler = cryocooler_ros.cli:main",
        ],
    },
)
