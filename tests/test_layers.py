"""The import layers: measures below reports and pictures, without a circle (issue 14, item 5)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _modules_after(statement: str) -> set[str]:
    """The edgelbp modules a fresh interpreter holds after running ``statement``."""
    code = f"{statement}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout
    return {m for m in json.loads(out) if m.startswith("edgelbp")}


def test_retrieval_imports_no_report_method_or_picture():
    loaded = _modules_after("import edgelbp.retrieval")
    assert "edgelbp.retrieval" in loaded
    assert not loaded & {"edgelbp.report", "edgelbp.methods", "edgelbp.viz", "edgelbp.evaluation"}


def test_report_takes_the_measures_from_retrieval():
    loaded = _modules_after(
        "from edgelbp.report import MEASURES\nimport edgelbp.retrieval as r\n"
        "assert MEASURES is r.MEASURES"
    )
    assert "edgelbp.report" in loaded


def test_io_does_not_hold_the_collections():
    import edgelbp.io

    for name in (
        "DescriptorCollection",
        "save_descriptor_collection",
        "load_descriptor_collection",
        "read_descriptor_csv",
    ):
        assert not hasattr(edgelbp.io, name), name
