"""Where the suite's files live (tests import these names from here, never from conftest:
pytest loads conftest as a plugin, not as a module to share). Scenes and references are
the ones the CLI finds; ROOT is the checkout's root (README, scripts)."""

import os

from mi_pcb.cli import REFERENCE_DIR as REFERENCES, SCENE_DIR as SCENES  # noqa: F401

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
