# Copyright 2017 Open Source Robotics Foundation, Inc.
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""ament_flake8 on the package, as ``ros2 pkg create`` generates it (paths made explicit)."""

from pathlib import Path

import pytest

main_with_errors = pytest.importorskip(
    'ament_flake8.main', reason='ament_flake8 not installed (scripts/setup_env.sh installs it)'
).main_with_errors

ROOT = Path(__file__).resolve().parents[1]
# explicit paths: a plain '.' would also lint the venv inside the checkout
PATHS = [str(ROOT / p) for p in ('singular_filter', 'test', 'benchmarks', 'launch', 'setup.py')]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    """Check that ament_flake8 finds no problem in the package, its tests and benchmarks."""
    rc, errors = main_with_errors(argv=[p for p in PATHS if Path(p).exists()])
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
