"""
The README's parameter table, generated from :data:`singular_filter.ros.params.SPECS`.

``python -m singular_filter.tools.param_docs`` prints the Markdown table that belongs between the
``<!-- params:begin -->`` and ``<!-- params:end -->`` markers of README.md;
``python -m singular_filter.tools.param_docs --check README.md`` exits 1 when the README is out of
date. The test suite compares the two, so the table cannot drift from the code.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from singular_filter.ros.params import ParamSpec, SPECS

BEGIN = '<!-- params:begin -->'
END = '<!-- params:end -->'


def _default(spec: ParamSpec) -> str:
    value = spec.default
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, list):
        return '`[]`' if not value else f'`{value}`'
    return f'`{value:g}`' if isinstance(value, float) else f'`{value}`'


def _allowed(spec: ParamSpec) -> str:
    if spec.choices:
        return ', '.join(f'`{c}`' for c in spec.choices)
    if spec.range is not None:
        text = f'[{spec.range.min:g}, {spec.range.max:g}]'
        return text + (f' step {spec.range.step:g}' if spec.range.step else '')
    return ''


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def table() -> str:
    """The Markdown table, one row per parameter, in the order of the spec table."""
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
                    s.type,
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
    What ``text`` holds between the markers (stripped of surrounding blank lines), or
    None when the markers are absent.
    """
    start, stop = text.find(BEGIN), text.find(END)
    if start < 0 or stop < start:
        return None
    return text[start + len(BEGIN) : stop].strip('\n') + '\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        '--check',
        metavar='README',
        type=Path,
        help='compare with the table in this file instead of printing',
    )
    args = parser.parse_args(argv)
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
            'python -m singular_filter.tools.param_docs',
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
