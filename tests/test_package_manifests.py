"""Every package's package.xml declares what its modules import, so `rosdep install` on a real
ROS 2 install brings it all (an import the manifest misses works here only because the venv has
it)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

SRC = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'src'
PACKAGES = sorted(p for p in SRC.iterdir() if (p / 'setup.py').is_file())
# Python module -> rosdep key, where they differ. Keys of PyPI-only libraries follow rosdep's
# ``python3-<name>-pip`` convention.
ROSDEP = {
    'cv2': 'python3-opencv',
    'matplotlib': 'python3-matplotlib',
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'serial': 'python3-serial',
    'tqdm': 'python3-tqdm',
    'yaml': 'python3-yaml',
    'numba': 'python3-numba',
    'rosbags': 'python3-rosbags',
    'mcap': 'python3-mcap-pip',
    'skfuzzy': 'python3-scikit-fuzzy-pip',
    'cma': 'python3-cma-pip',
    'ray': 'python3-ray-pip',
    'foxglove': 'python3-foxglove-sdk-pip',
}


def imports(package: Path) -> set[str]:
    """Top-level modules imported by the package's own modules (tests aside), stdlib excluded."""
    found: set[str] = set()
    for path in (package / package.name).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                found |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.add(node.module.split('.')[0])
    return found - set(sys.stdlib_module_names) - {package.name}


@pytest.mark.parametrize('package', PACKAGES, ids=lambda p: p.name)
def test_package_xml_declares_every_import(package: Path) -> None:
    manifest = parse_package(str(package / 'package.xml'))
    declared = {d.name for d in manifest.exec_depends + manifest.build_export_depends}
    declared |= {d.name for d in getattr(manifest, 'depends', [])}
    needed = {ROSDEP.get(m, m) for m in imports(package)}
    assert needed <= declared, f'{package.name}/package.xml misses {sorted(needed - declared)}'


def test_the_check_sees_a_missing_import(tmp_path: Path) -> None:
    pkg = tmp_path / 'demo_pkg'
    (pkg / 'demo_pkg').mkdir(parents=True)
    (pkg / 'demo_pkg' / 'core.py').write_text('import numpy\nfrom yaml import load\nimport os\n')
    assert imports(pkg) == {'numpy', 'yaml'}
