"""The README says what the package does: its examples run, its options exist, its map is true.

Conventions in README.md that this test reads:

- ``<!-- no-test -->`` on the line before a fenced ```` ```python ```` block: the block is not
  run (it needs data, a cluster or minutes). Every other Python block is run, in README order,
  in one namespace, in a temporary folder.
- ``<!-- test-setup -->`` on the line before a ```` ```bash ```` block: the block that makes the
  examples' files (``fragment.ply``, ``meshes/``, ``labels.csv``, ...); it is run with bash in
  that folder before the Python blocks (``edgelbp`` as ``python -m edgelbp``, the same command,
  and ``python`` as the interpreter running the tests).
- The one ```` ```xml ```` block (lines of a MeshLab filter script) is wrapped in a
  ``<FilterScript>`` and applied to ``fragment.ply``.
- Every ``edgelbp SUBCOMMAND ...`` line of a code block, and every inline code span that starts
  with ``edgelbp SUBCOMMAND``, has its options checked against that subcommand's argparse
  parser (:func:`edgelbp.cli.build_parser`), including the options named in a trailing ``#``
  comment; a bare inline option (```--strict```) must exist in some subcommand or script.
- The table under "## Where things are": every path in its first column exists, and every
  module of ``edgelbp/`` and of the folders it lists is named in it.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")

FENCE = re.compile(r"(?:^(<!--[^\n]*-->)\n)?^```(\w*)\n(.*?)^```", re.M | re.S)


def _blocks(language: str) -> list[tuple[str, str]]:
    """(marker comment or '', code) of every fenced block of ``language``, in order."""
    return [(m[1] or "", m[3]) for m in FENCE.finditer(README) if m[2] == language]


def _prose() -> str:
    return FENCE.sub("", README)


# --- (a) the Python examples run ---------------------------------------------------------------


@pytest.fixture(scope="module")
def examples(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the examples' files, made by the README's own setup block."""
    setups = [code for mark, code in _blocks("bash") if mark == "<!-- test-setup -->"]
    assert len(setups) == 1, "README.md needs one <!-- test-setup --> bash block"
    python = shlex.quote(sys.executable)  # this interpreter, whatever 'python' is on PATH
    script = re.sub(r"(?<![\w/.-])python(?= )", python, setups[0])
    script = re.sub(r"^edgelbp ", f"{python} -m edgelbp ", script, flags=re.M)
    folder = tmp_path_factory.mktemp("readme")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(ROOT / "plugin"), *sys.path]))
    done = subprocess.run(
        ["bash", "-e", "-c", script], cwd=folder, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    for name in ("fragment.ply", "vase.ply", "sherd.ply", "labels.csv", "meshes/bunny.ply"):
        assert (folder / name).is_file(), name
    return folder


def test_python_examples_run(examples: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    runnable = [code for mark, code in _blocks("python") if mark != "<!-- no-test -->"]
    assert len(runnable) >= 4, "the README's Python examples are no longer found"
    monkeypatch.chdir(examples)
    namespace: dict = {"__name__": "readme"}
    for k, code in enumerate(runnable, start=1):
        exec(compile(code, f"README.md python block {k}", "exec"), namespace)
    # what the examples' comments say they give
    n = len(namespace["V"])
    assert namespace["codes"].values.shape == (n, 5)
    assert namespace["res"].region.shape == (n,) and namespace["res"].region.dtype == bool
    assert (examples / "fragment_lbp.ply").is_file() and (examples / "pipeline.mlx").is_file()


def test_filter_script_example_runs(examples: Path) -> None:
    """The README's .mlx lines, inside a FilterScript, run on a MeshSet as it says."""
    import pymeshlab

    import edgelbp.plugin

    (xml,) = [code for _, code in _blocks("xml")]
    script = examples / "readme.mlx"
    script.write_text(f"<!DOCTYPE FilterScript>\n<FilterScript>\n{xml}</FilterScript>\n")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(examples / "fragment.ply"))
    results = edgelbp.plugin.apply_filter_script(ms, script)
    assert len(results) == 3 and results[1]["radius_given"] == "2%"
    assert ms.current_mesh().has_vertex_color()


# --- (b) every option the README names exists --------------------------------------------------


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _parser_of(words: list[str]) -> tuple[argparse.ArgumentParser, int]:
    """The parser of ``edgelbp WORDS...`` and how many words name it (sub-subcommands too)."""
    from edgelbp.cli import build_parser

    parser = build_parser(words[:1])
    used = 0
    while used < len(words):
        choices = _subparsers(parser)
        if words[used] not in choices:
            break
        parser = choices[words[used]]
        used += 1
    return parser, used


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


def _command_lines() -> list[str]:
    lines = []
    for _, code in _blocks("bash"):
        lines += [ln.strip() for ln in code.replace("\\\n", " ").splitlines()]
    lines += re.findall(r"`([^`\n]+)`", _prose())
    return [ln for ln in lines if re.match(r"(edgelbp|python -m edgelbp) [a-z]", ln)]


def _mentioned_options(line: str) -> list[str]:
    words = re.split(r"[\s,;/|()]+", line)
    return [re.sub(r"=.*", "", w) for w in words if re.fullmatch(r"--?[a-zA-Z][\w-]*(=.*)?", w)]


def test_command_lines_use_options_that_exist() -> None:
    lines = _command_lines()
    assert len(lines) > 20, "the README's command lines are no longer found"
    wrong = []
    for line in lines:
        words = line.split("#")[0].split()
        words = words[3:] if words[0] == "python" else words[1:]
        if words[0] == "COMMAND":  # 'edgelbp COMMAND --help'
            continue
        parser, used = _parser_of(words)
        if used == 0:
            wrong.append(f"{line}: no subcommand {words[0]!r}")
            continue
        known = _options(parser)
        wrong += [f"{line}: {opt}" for opt in _mentioned_options(line) if opt not in known]
    assert not wrong, "options the README names that the parser has not:\n" + "\n".join(wrong)


def test_bare_options_exist_somewhere() -> None:
    from edgelbp.cli import build_parser

    known = set()
    for name in _subparsers(build_parser([])):
        parser, _ = _parser_of([name])
        known |= _options(parser)
        for sub in _subparsers(parser).values():
            known |= _options(sub)
    scripts = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "scripts").glob("*.py"))
    known |= set(re.findall(r"[\"'](--[a-z][\w-]*)[\"']", scripts))
    spans = re.findall(r"`(--[a-z][\w-]*)[^`]*`", _prose())
    assert spans, "the README's inline options are no longer found"
    missing = sorted({s for s in spans if s not in known})
    assert not missing, f"options named in the README that nothing defines: {missing}"


def test_user_options_are_all_mentioned() -> None:
    """Every option of a subcommand appears somewhere in the README (a user can find it)."""
    from edgelbp.cli import build_parser

    missing = []
    for name in _subparsers(build_parser([])):
        parser, _ = _parser_of([name])
        parsers = [parser, *_subparsers(parser).values()]
        for p in parsers:
            for action in p._actions:
                spellings = [s for s in action.option_strings if s not in ("-h", "--help")]
                if spellings and not any(
                    re.search(r"(?<![\w-])" + re.escape(s) + r"\b", README) for s in spellings
                ):
                    missing.append(f"edgelbp {name}: {spellings[0]}")
    assert not missing, "options the README never mentions:\n" + "\n".join(missing)


# --- names and links ---------------------------------------------------------------------------


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    obj = importlib.import_module(parts[0])
    for k, part in enumerate(parts[1:], start=1):
        if not hasattr(obj, part):
            importlib.import_module(".".join(parts[: k + 1]))
        obj = getattr(obj, part)
    return obj


def test_public_names_exist() -> None:
    names = sorted(set(re.findall(r"\bedgelbp(?:\.[A-Za-z_]\w*)+", README)))
    assert len(names) > 20
    missing = []
    for name in names:
        try:
            _resolve(name)
        except (ImportError, AttributeError):
            missing.append(name)
    assert not missing, f"names in the README that the package has not: {missing}"


def test_filters_and_their_parameters_exist() -> None:
    import pymeshlab

    import edgelbp.plugin  # noqa: F401  registers the filters

    filters = set(re.findall(r"\b(?:compute|get)_\w*edgelbp\w*", README))
    assert len(filters) == 4
    for name in filters:
        assert hasattr(pymeshlab.MeshSet, name), name
    table = re.findall(r"^\| `((?:compute|get)_\w+)` \|[^|]*\| (.*) \|$", README, re.M)
    assert len(table) == 4, "the README's table of filters is no longer found"
    for name, params in table:
        listed = set(re.findall(r"`(\w+)`", params))
        actual = set(inspect.signature(getattr(pymeshlab.MeshSet, name)).parameters) - {"self"}
        assert listed == actual, (name, listed ^ actual)


def test_links_resolve() -> None:
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    broken = []
    for f in files:
        for target in re.findall(r"\]\(([^)\s#]+)", f.read_text(encoding="utf-8")):
            if not target.startswith(("http://", "https://")) and not (f.parent / target).exists():
                broken.append(f"{f.relative_to(ROOT)} -> {target}")
    assert not broken, broken


# --- (c) the map of the code -------------------------------------------------------------------


def _code_map() -> list[tuple[list[Path], str]]:
    section = README.split("## Where things are", 1)[1]
    rows = re.findall(r"^\| (`[^|]+) \| (.*) \|$", section, re.M)
    out = []
    for first, text in rows:
        spans = re.findall(r"`([^`]+)`", first)
        base = Path(spans[0]).parent if not spans[0].endswith("/") else Path(spans[0])
        paths = [Path(spans[0])] + [base / s if "/" not in s else Path(s) for s in spans[1:]]
        out.append((paths, first + " " + text))
    return out


def test_code_map_paths_exist() -> None:
    rows = _code_map()
    assert len(rows) > 20
    missing = [str(p) for paths, _ in rows for p in paths if not (ROOT / p).exists()]
    assert not missing, f"paths in 'Where things are' that do not exist: {missing}"


@pytest.mark.parametrize(
    "folder",
    [
        "edgelbp",
        "edgelbp/_kernels",
        "edgelbp/baselines",
        "edgelbp/viz",
        "plugin/pymeshlab_edgelbp",
        "scripts",
    ],
)
def test_code_map_lists_every_module(folder: str) -> None:
    rows = _code_map()
    listed = {ROOT / p for paths, _ in rows for p in paths}
    folder_rows = [text for paths, text in rows if any(ROOT / p == ROOT / folder for p in paths)]
    unlisted = []
    for module in sorted((ROOT / folder).glob("*.py")):
        if module in listed or (module.name == "__init__.py" and folder_rows):
            continue  # a package's __init__ is the folder's own row
        if any(re.search(rf"`{re.escape(module.stem)}(\.py)?`", text) for text in folder_rows):
            continue
        unlisted.append(module.name)
    assert not unlisted, f"modules of {folder}/ that 'Where things are' does not name: {unlisted}"
