"""Writes the README's parameter tables from the one table in mi_pcb.parameters.

Each table sits between ``<!-- parameters: GROUP -->`` and ``<!-- /parameters -->``;
tests/test_parameters.py fails when the README drifts from the table.

    python scripts/make_parameter_docs.py
"""

import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from mi_pcb.atomic_write import write_text  # noqa: E402
from mi_pcb.parameters import markdown_table  # noqa: E402

SECTION = re.compile(r'(<!-- parameters: (\w+) -->\n)(.*?)(<!-- /parameters -->)', re.S)


def generated(readme_text):
    """The README text with every parameter section regenerated."""
    return SECTION.sub(lambda m: m.group(1) + markdown_table(m.group(2)) + '\n' + m.group(4),
                       readme_text)


if __name__ == '__main__':
    path = os.path.join(ROOT, 'README.md')
    with open(path) as f:
        text = f.read()
    write_text(path, generated(text))
    print(f'wrote the parameter tables of {path}')
