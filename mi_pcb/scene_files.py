"""The files a Mitsuba scene file reads: itself, its includes, meshes, textures, clouds.

Used to refuse an output path that would overwrite an input. The XML is read as text,
not loaded: every ``value`` or ``filename`` attribute (after ``$name`` substitution from
``<default>`` elements and ``-D`` definitions) that names an existing file, relative to
the file that mentions it, the top scene's folder or the working directory, counts.
Naming too many files is harmless (an output is only refused); naming too few is not.
"""

import os
import re
import xml.etree.ElementTree as ET

_PARAMETER = re.compile(r'\$(\w+)')


def _candidates(value, folders):
    if os.path.isabs(value):
        return [value]
    return [os.path.join(folder, value) for folder in folders]


def scene_inputs(scene_file, defines=None):
    """Real paths of every existing file `scene_file` reads (itself included)."""
    defines = dict(defines or {})
    top = os.path.dirname(os.path.abspath(scene_file))
    found, parsed, pending = set(), set(), [os.path.abspath(scene_file)]
    for value in defines.values():
        for path in _candidates(value, (top, os.getcwd())):
            if os.path.isfile(path):
                found.add(os.path.realpath(path))
    while pending:
        xml_file = pending.pop()
        real = os.path.realpath(xml_file)
        if real in parsed:
            continue
        parsed.add(real)
        found.add(real)
        try:
            root = ET.parse(xml_file).getroot()
        except (ET.ParseError, OSError):
            continue  # Mitsuba's loader reports it; here it is only an input
        values = dict(defines)
        for element in root.iter('default'):
            values.setdefault(element.get('name'), element.get('value', ''))
        folders = (os.path.dirname(xml_file), top, os.getcwd())
        for element in root.iter():
            for attribute in ('value', 'filename'):
                text = element.get(attribute)
                if not text:
                    continue
                text = _PARAMETER.sub(lambda m: values.get(m.group(1), m.group(0)), text)
                for path in _candidates(text, folders):
                    if not os.path.isfile(path):
                        continue
                    if element.tag == 'include':
                        pending.append(os.path.abspath(path))
                    found.add(os.path.realpath(path))
    return found
