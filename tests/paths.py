"""Where the suite's scenes and stored references live (tests import these names from
here, never from conftest: pytest loads conftest as a plugin, not as a module to share)."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, 'scenes')
REFERENCES = os.path.join(ROOT, 'reference_renders')
