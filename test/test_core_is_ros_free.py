"""The numerical core imports no ROS package, so it runs (and is tested) without ROS."""

from pathlib import Path
import pkgutil
import subprocess
import sys

import singular_filter

REPO = Path(__file__).resolve().parents[1]

#: the subpackages that must run without ROS: the core, and the tools that only need the core
ROS_FREE = ('singular_filter.core', 'singular_filter.tools.reproduction')
FORBIDDEN = (
    'rclpy',
    'std_msgs',
    'geometry_msgs',
    'sensor_msgs',
    'diagnostic_msgs',
    'rcl_interfaces',
    'builtin_interfaces',
    'std_srvs',
    'trajectory_msgs',
)

_PROBE = r"""
import importlib, importlib.abc, sys
FORBIDDEN = {forbidden!r}

class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in FORBIDDEN:
            raise ImportError(f"core module imported ROS package {{name!r}}")
        return None

sys.meta_path.insert(0, Block())
for mod in {modules!r}:
    importlib.import_module(mod)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in FORBIDDEN)
if leaked:
    raise SystemExit(f"ROS modules loaded: {{leaked}}")
print("ok", len({modules!r}))
"""


def core_modules() -> list[str]:
    """
    Every module of the package (discovered, so new ones are covered) except the ROS ones.

    ``__main__`` modules are skipped: importing one runs its program.
    """
    names = list(ROS_FREE)
    for info in pkgutil.walk_packages(singular_filter.__path__, prefix='singular_filter.'):
        if info.name.startswith(tuple(p + '.' for p in ROS_FREE)) and not info.name.endswith(
            '.__main__'
        ):
            names.append(info.name)
    return sorted(names)


def test_module_discovery_finds_the_core():
    """Discovery sees the core modules and none of the ROS ones."""
    names = core_modules()
    for expected in (
        'singular_filter.core.solver',
        'singular_filter.core.kinematics',
        'singular_filter.core.joint_integrator',
        'singular_filter.core.models',
        'singular_filter.tools.reproduction.cli',
    ):
        assert expected in names
    assert not any(
        n.startswith(('singular_filter.ros', 'singular_filter.tools.demo')) for n in names
    )


def test_core_modules_import_without_any_ros_package():
    """Every core module imports with ROS imports made to fail, and loads no ROS module."""
    modules = core_modules()
    code = _PROBE.format(forbidden=FORBIDDEN, modules=modules)
    proc = subprocess.run(
        [sys.executable, '-c', code], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == f'ok {len(modules)}'


def test_the_probe_does_catch_a_ros_import():
    """The blocking hook really fails an import of rclpy (the test above is not vacuous)."""
    code = _PROBE.format(forbidden=FORBIDDEN, modules=['singular_filter.ros.simulator_node'])
    proc = subprocess.run(
        [sys.executable, '-c', code], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode != 0
    assert 'imported ROS package' in proc.stderr
