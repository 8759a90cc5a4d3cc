"""package.xml and setup.py declare what the code needs; every folder of modules is a package."""
import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: import name -> rosdep key, for the imports whose key is not their own name
ROSDEP = {"numpy": "python3-numpy", "scipy": "python3-scipy", "sympy": "python3-sympy", "yaml": "python3-yaml",
          "matplotlib": "python3-matplotlib", "mcap": "python3-mcap", "zstandard": "python3-zstandard",
          "casadi": "python3-casadi-pip", "tqdm": "python3-tqdm", "symengine": "python3-symengine",
          "ray": "python3-ray-pip",
          "threadpoolctl": "python3-threadpoolctl"}


def _third_party_imports() -> dict[str, str]:
    found = {}
    files = list((ROOT / "robust_planner").rglob("*.py")) + list((ROOT / "launch").glob("*.py"))
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != "robust_planner":
                    found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def test_package_xml_declares_every_import():
    declared = {e.text for e in ET.parse(ROOT / "package.xml").getroot() if e.tag.endswith("depend")}
    missing = {mod: where for mod, where in _third_party_imports().items() if ROSDEP.get(mod, mod) not in declared}
    assert not missing, f"imports missing from package.xml: {missing}"


def test_scan_sees_the_imports_it_checks():  # the oracle above is not vacuous
    found = _third_party_imports()
    assert {"rclpy", "numpy", "launch_ros", "mcap", "builtin_interfaces"} <= set(found)


@pytest.mark.parametrize("folder", sorted(p.parent for p in (ROOT / "robust_planner").rglob("*.py")))
def test_every_module_folder_is_a_package(folder):
    assert (folder / "__init__.py").is_file(), f"{folder} is left out of wheels and colcon installs"


def test_ament_layout_of_executables():
    cfg = (ROOT / "setup.cfg").read_text()
    assert "install_scripts=$base/lib/robust_planner" in cfg and "script_dir=$base/lib/robust_planner" in cfg
