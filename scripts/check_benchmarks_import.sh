#!/usr/bin/env bash
# Every benchmark module imports (no test imports benchmarks/, so nothing else would notice
# a benchmark broken by a move; README figures cite these commands). Needs .venv.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${SINGULAR_FILTER_VENV:-.venv}/bin/python
"$PY" - <<'PY'
import importlib
import pathlib
import sys

failed = []
for path in sorted(pathlib.Path('benchmarks').glob('*.py')):
    if path.stem == '__init__':
        continue
    try:
        importlib.import_module(f'benchmarks.{path.stem}')
    except Exception as exc:  # report every broken module, not only the first
        failed.append(f'benchmarks.{path.stem}: {type(exc).__name__}: {exc}')
print('\n'.join(failed) or 'benchmarks import: OK')
sys.exit(1 if failed else 0)
PY
