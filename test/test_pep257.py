# Copyright 2015 Open Source Robotics Foundation, Inc.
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

"""ament_pep257 on the package, as ``ros2 pkg create`` generates it (paths made explicit)."""

from pathlib import Path

import pytest

main = pytest.importorskip(
    'ament_pep257.main', reason='ament_pep257 not installed (scripts/setup_env.sh installs it)'
).main

ROOT = Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / p) for p in ('singular_filter', 'test', 'benchmarks', 'launch')]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """Check that ament_pep257 finds no docstring problem in the package, tests, benchmarks."""
    rc = main(argv=[p for p in PATHS if Path(p).exists()])
    assert rc == 0, 'Found code style errors / warnings'
