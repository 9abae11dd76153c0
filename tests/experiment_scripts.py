"""Load a script of ``experiments/`` as a module, for the tests of the benches.

The scripts are not a package (each runs as ``python experiments/NAME.py``), so the tests
load them by path. The module is registered in ``sys.modules`` under its name because
the scripts' dataclasses look their module up there."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


def load(name: str) -> ModuleType:
    """``experiments/<name>.py``, executed once per call."""
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
