"""An adversarial user's audit of the public surface: each test is a case that went wrong.

Every case here once ended in an "unexpected ... (this is a bug)" line, a raw Python exception
from a public call, or a message that named the wrong thing. Real files (pymeshlab's sample
bone, painted, via :mod:`test_messy_scans`), real archives and MeshSets; what each test asserts
is what the user now sees.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_messy_scans import bone, run_cli, write_ply

from edgelbp.io import load_codes


@pytest.fixture(scope="module")
def painted(tmp_path_factory) -> Path:
    """The painted bone as a plain PLY."""
    return write_ply(tmp_path_factory.mktemp("plain") / "bone.ply", *bone())


# --- non-ASCII file names ------------------------------------------------------------------


def test_codes_of_a_file_with_a_non_ascii_name_are_written(tmp_path, capsys, painted):
    # was: "unexpected ValueError: non-ASCII character in comment" (plyfile's header is ASCII)
    folder = tmp_path / "fouilles é 2024"
    folder.mkdir()
    source = folder / "tesson à décor.ply"
    source.write_bytes(painted.read_bytes())
    out = folder / "tesson codes.ply"
    code, lines, _ = run_cli(capsys, "codes", source, "-o", out)
    assert code == 0, lines
    reference = tmp_path / "ref.ply"
    assert run_cli(capsys, "codes", painted, "-o", reference)[0] == 0
    got, want = load_codes(out), load_codes(reference)
    assert np.array_equal(got.values, want.values)
    assert got.parameters == want.parameters  # the header comment still parses
    assert any("tesson" in c for c in got.comments)


def test_locate_with_a_non_ascii_query_name_is_written(tmp_path, capsys, painted):
    query = tmp_path / "échantillon.ply"
    query.write_bytes(painted.read_bytes())
    out = tmp_path / "où.ply"
    args = ("locate", painted, "--query", query, "-o", out, "--window", "15%")
    code, lines, _ = run_cli(capsys, *args)
    assert code == 0, lines
    assert out.is_file()
