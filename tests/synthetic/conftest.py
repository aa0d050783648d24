"""Make `vkfusion.synthetic` resolve from this checkout.

An editable install elsewhere can map the top-level `vkfusion` package to another checkout; the
subpackage under test is then looked up in this checkout's package directory first.
"""
from pathlib import Path

import vkfusion

_PACKAGE_DIR = str(Path(__file__).resolve().parents[2] / "vkfusion")
if _PACKAGE_DIR not in vkfusion.__path__:
    vkfusion.__path__.insert(0, _PACKAGE_DIR)
