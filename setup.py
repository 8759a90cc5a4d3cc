"""ament_python / pip package of robust_planner. Versions are pinned in requirements.txt only."""
from glob import glob

from setuptools import find_packages, setup

package_name = "robust_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "benchmarks"]),
    package_data={package_name: ["py.typed", "ros/*.xml", "dynamics/derived/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/examples", glob("examples/*.py") + glob("examples/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/msg_docs", glob("msg_docs/*.md")),
        # the typed interfaces' source, for `robust-planner build-interfaces` in an installed copy
        ("share/" + package_name + "/robust_planner_interfaces",
         ["robust_planner_interfaces/package.xml", "robust_planner_interfaces/CMakeLists.txt"]),
        ("share/" + package_name + "/robust_planner_interfaces/srv", glob("robust_planner_interfaces/srv/*.srv")),
        ("share/" + package_name + "/robust_planner_interfaces/action",
         glob("robust_planner_interfaces/action/*.action")),
    ],
    python_requires=">=3.10",
    install_requires=["numpy", "scipy", "sympy", "symengine", "PyYAML", "matplotlib", "mcap", "zstandard", "casadi", "tqdm", "threadpoolctl"],
    extras_require={"ray": ["ray"]},  # robust-planner library --address (the local pool needs nothing)
    zip_safe=False,
    maintainer="robust_planner developers",
    maintainer_email="robust-planner@example.com",
    description="Robust minimum-effort motion planning for flexible mechatronic systems",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "robust-planner = robust_planner.cli:main",
            "planner_node = robust_planner.ros.planner_node:main",
            "planner_lifecycle_node = robust_planner.ros.planner_lifecycle_node:main",
            "plant_node = robust_planner.ros.plant_node:main",
            "recorder_node = robust_planner.ros.recorder_node:main",
        ],
    },
)
