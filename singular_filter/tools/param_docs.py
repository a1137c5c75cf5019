"""
The README's parameter table, generated from :data:`singular_filter.ros.filter_params.SPECS`.

``python -m singular_filter.tools.param_docs`` prints the Markdown table that belongs between the
``<!-- params:begin -->`` and ``<!-- params:end -->`` markers of README.md;
``python -m singular_filter.tools.param_docs --check README.md`` exits 1 when the README is out of
date. The test suite compares the two, so the table cannot drift from the code.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from singular_filter.ros.filter_params import SPECS
from singular_filter.ros.param_schema import ParamSpec

BEGIN = '<!-- params:begin -->'
END = '<!-- params:end -->'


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


def readme_table(text: str) -> str | None:
    """
    Return what ``text`` holds between the markers, or None when they are absent.

    Surrounding blank lines are stripped.
    """
    start, stop = text.find(BEGIN), text.find(END)
    if start < 0 or stop < start:
        return None
    first = start + len(BEGIN)
    return text[first:stop].strip('\n') + '\n'


def write_table(path: Path) -> bool:
    """Replace the table between the markers of ``path``; return False if it has none."""
    text = path.read_text(encoding='utf-8')
    start, stop = text.find(BEGIN), text.find(END)
    if start < 0 or stop < start:
        return False
    path.write_text(
        text[: start + len(BEGIN)] + '\n' + table() + '\n' + text[stop:], encoding='utf-8'
    )
    return True


def main(argv: list[str] | None = None) -> int:
    """Print the table, check it against a README (``--check``) or rewrite it (``--write``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        '--check',
        metavar='README',
        type=Path,
        help='compare with the table in this file instead of printing',
    )
    group.add_argument(
        '--write', metavar='README', type=Path, help='replace the table in this file'
    )
    args = parser.parse_args(argv)
    if args.write is not None:
        if write_table(args.write):
            return 0
        print(f'{args.write}: no {BEGIN} ... {END} markers', file=sys.stderr)
        return 1
    if args.check is None:
        sys.stdout.write(table())
        return 0
    current = readme_table(args.check.read_text(encoding='utf-8'))
    if current is None:
        print(f'{args.check}: no {BEGIN} ... {END} markers', file=sys.stderr)
        return 1
    if current != table():
        print(
            f'{args.check}: parameter table is out of date; regenerate it with '
            'python -m singular_filter.tools.param_docs --write README.md',
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
