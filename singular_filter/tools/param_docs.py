"""
The README's generated tables: parameters and statuses.

The parameter table comes from :data:`singular_filter.ros.filter_params.SPECS`, the status
table from :data:`singular_filter.core.status.STATUS_TABLE`.
``python -m singular_filter.tools.param_docs`` prints the Markdown table that belongs between the
``<!-- params:begin -->`` and ``<!-- params:end -->`` markers of README.md (``--statuses``: the
one between ``<!-- statuses:begin -->`` and ``<!-- statuses:end -->``);
``python -m singular_filter.tools.param_docs --check README.md`` exits 1 when either table of the
README is out of date, ``--write README.md`` rewrites both. The test suite compares them, so the
tables cannot drift from the code.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from singular_filter.core.status import STATUS_TABLE
from singular_filter.ros.filter_params import SPECS
from singular_filter.ros.param_schema import ParamSpec

BEGIN = '<!-- params:begin -->'
END = '<!-- params:end -->'
STATUS_BEGIN = '<!-- statuses:begin -->'
STATUS_END = '<!-- statuses:end -->'


def _default(spec: ParamSpec) -> str:
    if spec.derived:
        return 'from the model'
    value = spec.default
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, list):
        return '`[]`' if not value else f'`{value}`'
    return f'`{value:g}`' if isinstance(value, float) else f'`{value}`'


def _allowed(spec: ParamSpec) -> str:
    if spec.choices:
        return ', '.join(f'`{c}`' for c in spec.choices)
    if spec.bounds is not None:
        text = f'[{spec.bounds.low:g}, {spec.bounds.high:g}]'
        return text + (f' step {spec.bounds.step:g}' if spec.bounds.step else '')
    return ''


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def table() -> str:
    """Return the Markdown table, one row per parameter, in the order of the spec table."""
    rows = [
        '| Parameter | Type | Default | Allowed | Restart | Description |',
        '|---|---|---|---|---|---|',
    ]
    for s in SPECS:
        rows.append(
            '| '
            + ' | '.join(
                (
                    f'`{s.name}`',
                    s.kind,
                    _default(s),
                    _allowed(s),
                    'yes' if s.read_only else '',
                    _cell(s.description),
                )
            )
            + ' |'
        )
    return '\n'.join(rows) + '\n'


def status_table() -> str:
    """Return the Markdown table of the statuses: code, name, /diagnostics level, meaning."""
    rows = [
        '| Code | Status | /diagnostics level | Meaning |',
        '|---|---|---|---|',
    ]
    for status, (level, meaning) in STATUS_TABLE.items():
        rows.append(f'| {int(status)} | `{status.name}` | {level} | {_cell(meaning)} |')
    return '\n'.join(rows) + '\n'


#: (begin marker, end marker, generator) of each generated table of the README
TABLES = ((BEGIN, END, table), (STATUS_BEGIN, STATUS_END, status_table))


def readme_table(text: str, begin: str = BEGIN, end: str = END) -> str | None:
    """
    Return what ``text`` holds between the markers, or None when they are absent.

    Surrounding blank lines are stripped.
    """
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        return None
    first = start + len(begin)
    return text[first:stop].strip('\n') + '\n'


def write_table(path: Path) -> bool:
    """Replace every generated table of ``path``; return False if a pair of markers is absent."""
    text = path.read_text(encoding='utf-8')
    for begin, end, generate in TABLES:
        start, stop = text.find(begin), text.find(end)
        if start < 0 or stop < start:
            return False
        text = text[: start + len(begin)] + '\n' + generate() + '\n' + text[stop:]
    path.write_text(text, encoding='utf-8')
    return True


def main(argv: list[str] | None = None) -> int:
    """Print a table, check the README's (``--check``) or rewrite them (``--write``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        '--check',
        metavar='README',
        type=Path,
        help='compare with the tables in this file instead of printing',
    )
    group.add_argument(
        '--write', metavar='README', type=Path, help='replace the tables in this file'
    )
    group.add_argument(
        '--statuses', action='store_true', help='print the status table, not the parameters'
    )
    args = parser.parse_args(argv)
    if args.write is not None:
        if write_table(args.write):
            return 0
        print(f'{args.write}: a pair of table markers is missing', file=sys.stderr)
        return 1
    if args.check is None:
        sys.stdout.write(status_table() if args.statuses else table())
        return 0
    text = args.check.read_text(encoding='utf-8')
    for begin, end, generate in TABLES:
        current = readme_table(text, begin, end)
        if current is None:
            print(f'{args.check}: no {begin} ... {end} markers', file=sys.stderr)
            return 1
        if current != generate():
            print(
                f'{args.check}: the table between {begin} and {end} is out of date; '
                'regenerate it with python -m singular_filter.tools.param_docs --write README.md',
                file=sys.stderr,
            )
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
