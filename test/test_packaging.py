"""Packaging: package.xml, setup.py and setup.cfg agree with each other and with the code."""

import ast
import configparser
import importlib
from pathlib import Path
import sys
import xml.etree.ElementTree as ET

import pytest
import setuptools
import singular_filter

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'singular_filter'

#: top-level import name -> (rosdep key for package.xml, PyPI name for install_requires or None
#: when the dependency comes from the ROS installation, not from pip)
DEPENDENCIES = {
    'rclpy': ('rclpy', None),
    'std_msgs': ('std_msgs', None),
    'geometry_msgs': ('geometry_msgs', None),
    'sensor_msgs': ('sensor_msgs', None),
    'diagnostic_msgs': ('diagnostic_msgs', None),
    'std_srvs': ('std_srvs', None),
    'trajectory_msgs': ('trajectory_msgs', None),
    'rcl_interfaces': ('rcl_interfaces', None),
    'builtin_interfaces': ('builtin_interfaces', None),
    'trajectory_msgs': ('trajectory_msgs', None),
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'pinocchio': ('pinocchio', 'pin'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'yaml': ('python3-yaml', 'PyYAML'),
}
TEST_DEPENDENCIES = {'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis'}


def _manifest() -> ET.Element:
    return ET.parse(REPO / 'package.xml').getroot()


def _deps(tag: str) -> set[str]:
    root = _manifest()
    return {e.text.strip() for e in root.iter(tag)} | {e.text.strip() for e in root.iter('depend')}


def _setup_kwargs(monkeypatch) -> dict:
    """Run setup.py with setuptools.setup replaced by a recorder; return its arguments."""
    captured = {}
    monkeypatch.setattr(setuptools, 'setup', lambda **kw: captured.update(kw))
    monkeypatch.chdir(REPO)
    code = compile((REPO / 'setup.py').read_text(), str(REPO / 'setup.py'), 'exec')
    exec(code, {'__name__': '__main__', '__file__': str(REPO / 'setup.py')})
    return captured


def _third_party_imports(folder: Path) -> dict[str, set[str]]:
    """
    Map the top-level names of absolute imports in every .py under `folder` to their files.

    The standard library, __future__ and this package are left out.
    """
    found: dict[str, set[str]] = {}
    for path in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top not in (PACKAGE, '__future__'):
                    found.setdefault(top, set()).add(str(path.relative_to(REPO)))
    return found


def test_manifest_is_format_3_ament_python_with_the_package_identity():
    """
    package.xml is format 3, ament_python, and matches the package identity.

    Its name and version match setup.py and __version__.
    """
    root = _manifest()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'
    assert root.findtext('license') == 'Apache-2.0'
    assert root.findtext('version') == singular_filter.__version__
    assert root.find('maintainer') is not None and root.find('maintainer').get('email')


def test_every_imported_third_party_module_is_declared(monkeypatch):
    """
    Each module the package imports is declared.

    Its rosdep key is in package.xml and, unless ROS provides it, its PyPI name in
    install_requires.
    """
    imports = _third_party_imports(REPO / PACKAGE)
    unknown = {m: sorted(p) for m, p in imports.items() if m not in DEPENDENCIES}
    assert not unknown, f'add these imports to DEPENDENCIES and package.xml: {unknown}'
    exec_deps = _deps('exec_depend')
    requires = set(_setup_kwargs(monkeypatch)['install_requires'])
    for module in imports:
        key, pypi = DEPENDENCIES[module]
        assert key in exec_deps, f'package.xml lacks <exec_depend>{key}</exec_depend> ({module})'
        if pypi is not None:
            assert pypi in requires, f'setup.py install_requires lacks {pypi!r} ({module})'
    assert 'rclpy' not in requires  # comes from ROS (or the ros-jazzy-* wheels), not from pip


def test_test_imports_are_test_dependencies():
    """Pytest and hypothesis, which the tests import, are <test_depend>s."""
    imports = _third_party_imports(REPO / 'test')
    test_deps = _deps('test_depend')
    for module, key in TEST_DEPENDENCIES.items():
        if module in imports:
            assert key in test_deps


def test_console_scripts_resolve_to_callables(monkeypatch):
    """Every console_scripts entry point names an importable module and a callable in it."""
    scripts = _setup_kwargs(monkeypatch)['entry_points']['console_scripts']
    assert {s.split('=')[0].strip() for s in scripts} >= {
        'filter_node',
        'simulator_node',
        'scripted_teleop',
        'singular_filter_demo',
    }
    for entry in scripts:
        name, target = (part.strip() for part in entry.split('='))
        module, attr = target.split(':')
        obj = importlib.import_module(module)
        for part in attr.split('.'):
            obj = getattr(obj, part)
        assert callable(obj), f'{name} -> {target} is not callable'


def test_data_files_exist_and_cover_the_ament_conventions(monkeypatch):
    """
    data_files exist and cover the ament conventions.

    They install the ament index marker, package.xml, every config YAML, the Fast DDS
    profile, and every URDF.
    """
    kwargs = _setup_kwargs(monkeypatch)
    installed = {(dest, src) for dest, files in kwargs['data_files'] for src in files}
    for _, src in installed:
        assert (REPO / src).is_file(), src
    assert ('share/ament_index/resource_index/packages', f'resource/{PACKAGE}') in installed
    assert (f'share/{PACKAGE}', 'package.xml') in installed
    for yaml in (REPO / 'config').glob('*.yaml'):
        assert (f'share/{PACKAGE}/config', f'config/{yaml.name}') in installed
    assert (f'share/{PACKAGE}/config', 'config/fastdds_udp_loopback.xml') in installed
    limits_files = sorted((REPO / 'config' / 'limits').glob('*.yaml'))
    assert limits_files
    for yaml in limits_files:
        assert (f'share/{PACKAGE}/config/limits', f'config/limits/{yaml.name}') in installed
    urdfs = sorted((REPO / PACKAGE / 'core' / 'models').glob('*.urdf'))
    assert urdfs
    for urdf in urdfs:
        assert (f'share/{PACKAGE}/models', f'{PACKAGE}/core/models/{urdf.name}') in installed
    assert kwargs['package_data'][f'{PACKAGE}.core.models'] == ['*.urdf']


def test_setup_cfg_sends_scripts_where_ros2_run_looks():
    """setup.cfg puts develop and install scripts in lib/<package> (the ament_python layout)."""
    cfg = configparser.ConfigParser()
    cfg.read(REPO / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{PACKAGE}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{PACKAGE}'


@pytest.mark.parametrize('script', ['setup_env.sh', 'test.sh', 'check_colcon_layout.sh'])
def test_shell_scripts_are_strict(script):
    """The setup, test and colcon scripts stop on the first error (set -euo pipefail)."""
    assert 'set -euo pipefail' in (REPO / 'scripts' / script).read_text()
