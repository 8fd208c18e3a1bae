"""The README's layout table names every module of the package and of the plugins."""

import os
import re

from paths import ROOT


def test01_layout_table_matches_the_tree():
    with open(os.path.join(ROOT, 'README.md')) as f:
        readme = f.read()
    table = readme[readme.index('## Layout'):]
    table = table[:table.index('\n## ', 1)]
    named = set(re.findall(r'`([\w/]+\.py)`', table))
    for folder in ('mi_pcb', 'plugins'):
        modules = {name for name in os.listdir(os.path.join(ROOT, folder))
                   if name.endswith('.py') and name != '__init__.py'}
        assert modules - named == set(), f'{folder}/ modules missing from the layout table'
    on_disk = set(os.listdir(os.path.join(ROOT, 'mi_pcb'))) | set(
        os.listdir(os.path.join(ROOT, 'plugins'))) | set(os.listdir(os.path.join(ROOT, 'scripts')))
    assert {name for name in named if '/' not in name} - on_disk == set(), \
        'the layout table names modules that do not exist'
