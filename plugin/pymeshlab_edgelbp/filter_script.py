"""MeshLab filter scripts (``.mlx``) in which edgeLBP filters stand beside MeshLab's own.

A filter script is the XML file MeshLab's *Filters > Show current filter script* and
``pymeshlab.MeshSet.save_filter_script`` write::

    <!DOCTYPE FilterScript>
    <FilterScript>
     <filter name="Remeshing: Isotropic Explicit Remeshing">
      <Param name="TargetLen" type="RichAbsPerc" value="0.02" min="0" max="1" .../>
     </filter>
     <filter name="compute_scalar_by_edgelbp_per_vertex">
      <Param name="rings" type="RichInt" value="5"/>
     </filter>
    </FilterScript>

A filter is named by MeshLab's display name (what MeshLab and PyMeshLab write) or by its
PyMeshLab python name; the edgeLBP filters by their python names. :func:`apply_filter_script`
checks the whole script against PyMeshLab's own filter list and parameters and the edgeLBP
filters' signatures before it runs anything, then runs it in order: the edgeLBP filters through
the plugin, MeshLab's through ``MeshSet.apply_filter``.

How values are read (MeshLab's XML writer, ``RichParameter::fillToXMLDocument``):
``RichBool`` true/false, ``RichInt``/``RichEnum`` (the index)/``RichMesh`` (the mesh id) an
integer, ``RichFloat``/``RichDynamicFloat`` a number, ``RichString`` and the file types text,
``RichColor`` attributes r g b a, ``RichPosition``/``RichDirection`` x y z, ``RichMatrix44f``
val0..val15 (row by row). ``RichAbsPerc`` (``RichPercentage``) holds an absolute length in
``value`` and the range it is a percentage of in ``min``..``max``: MeshLab's filters get the
length (``pymeshlab.PureValue``), as ``MeshSet.apply_filter_script`` gives them; the edgeLBP
filters, whose radius is meant per mesh, get the percentage
``100 * (value - min) / (max - min)`` (``pymeshlab.PercentageValue``) of the current mesh's
diagonal, and a ``RichFloat`` radius is a length. The old ``<xmlfilter>``/``<xmlparam>`` form
of MeshLab 2016 is read too, each value typed by the parameter it sets.
"""

from __future__ import annotations

import inspect
import keyword
import math
import os
import re
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any
from xml.parsers import expat
from xml.sax.saxutils import quoteattr

import numpy as np
import pymeshlab

from edgelbp._files import atomic_write_text
from edgelbp.errors import EdgeLBPError

from .filters import FILTERS, FilterError, _check_ring

__all__ = [
    "ScriptError",
    "Step",
    "apply_filter_script",
    "meshset_apply_filter",
    "load_filter_script",
    "python_filter_name",
    "save_filter_script",
]


class ScriptError(FilterError):
    """A filter script cannot run: the message names the script, line, filter and problem."""


@dataclass
class Step:
    """One filter of a script: its python name, its parameters (python values) and line."""

    name: str
    params: dict[str, Any] = field(default_factory=dict)
    line: int | None = None


# ---------------------------------------------------------------------------------------------
# Names: PyMeshLab's python names from MeshLab's display names.


def _python_name(name: str) -> str:
    """PyMeshLab's ``FilterFunctionSet::toPythonName`` (filter and parameter names)."""
    out = name.lower().replace(" ", "_").replace("/", "_").replace("-", "_")
    out = re.sub(r"[().,'\":+]+", "", out)
    return out + "_" if keyword.iskeyword(out) else out


@cache
def _renamed() -> dict[str, str]:
    """PyMeshLab 2022.2's renaming of its filters (old python name -> new), from its keys.txt."""
    keys = Path(pymeshlab.__file__).parent / "keys.txt"
    if not keys.is_file():
        return {}
    pairs = (line.split() for line in keys.read_text().splitlines())
    return {p[0]: p[1] for p in pairs if len(p) == 2}


@cache
def _meshlab_filters() -> frozenset[str]:
    return frozenset(pymeshlab.filter_list())


def python_filter_name(name: str) -> str | None:
    """The python name of a filter named in a script, or None when no filter has that name.

    An edgeLBP or PyMeshLab python name is itself; a MeshLab display name ("Remeshing: Isotropic
    Explicit Remeshing") becomes PyMeshLab's python name the way PyMeshLab derives it: its old
    python name (lower case, separators to ``_``), renamed by the table PyMeshLab ships.
    """
    if name in FILTERS or name in _meshlab_filters():
        return name
    old = _python_name(name)
    new = _renamed().get(old, old)
    return new if new in _meshlab_filters() else None


# ---------------------------------------------------------------------------------------------
# Parameter kinds: which XML types a parameter takes, and how a value becomes a python value.

_KIND_TYPES = {
    "bool": ("RichBool",),
    "int": ("RichInt", "RichEnum", "RichMesh"),
    "float": ("RichFloat", "RichDynamicFloat"),
    "percentage": ("RichAbsPerc", "RichPercentage"),
    # an edgeLBP length: a percentage of the diagonal, or an absolute RichFloat
    "length": ("RichAbsPerc", "RichPercentage", "RichFloat"),
    "str": ("RichString", "RichOpenFile", "RichSaveFile", "RichFileOpen", "RichFileSave"),
    "color": ("RichColor",),
    "point": ("RichPosition", "RichDirection", "RichPoint3f"),
    "matrix": ("RichMatrix44f", "RichMatrix44"),
    # the edgeLBP query: a mesh id or a descriptor file
    "query": ("RichMesh", "RichInt", "RichString", "RichOpenFile"),
}
_TYPE_KIND = {"bool": "bool", "int": "int", "float": "float", "str": "str"}


@cache
def _scratch() -> pymeshlab.MeshSet:
    """A MeshSet holding PyMeshLab's unit cube, to ask parameters of (never the user's)."""
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(Path(pymeshlab.__file__).parent / "tests/sample_meshes/cube.obj"))
    ms.compute_scalar_by_aspect_ratio_per_face()  # face quality, which 3 filters ask for
    ms.compute_scalar_by_function_per_vertex(q="x")
    return ms


#: What PyMeshLab raises (its exception classes are not subclasses of one another; a value
#: pybind11 cannot convert is a RuntimeError).
_PYMESHLAB_ERRORS = (
    pymeshlab.PyMeshLabException,
    pymeshlab.InvalidEnumException,
    pymeshlab.InvalidPercentageException,
    pymeshlab.MissingComponentException,
    pymeshlab.MissingCompactnessException,
    RuntimeError,
)


def _pymeshlab_message(exc: BaseException) -> str:
    """PyMeshLab's message on one line, without its "Failed to apply filter: NAME" header."""
    text = re.sub(r"^Failed to apply filter: \S+\s+", "", str(exc).strip())
    return " ".join(text.removeprefix("Details:").split())


@cache
def _meshlab_kinds(name: str) -> dict[str, str]:
    """Parameter python name -> kind, for a MeshLab filter, from PyMeshLab itself.

    ``MeshSet.filter_parameter_values`` gives each parameter's python value, hence its kind; a
    float it refuses as a plain float is a percentage (PyMeshLab wants PercentageValue or
    PureValue there).
    """
    ms = _scratch()
    kinds = {}
    for param, value in ms.filter_parameter_values(name).items():
        if isinstance(value, bool):
            kinds[param] = "bool"
        elif isinstance(value, pymeshlab.Color):
            kinds[param] = "color"
        elif isinstance(value, np.ndarray):
            kinds[param] = "matrix" if value.shape == (4, 4) else "point"
        elif isinstance(value, float):
            try:
                ms.filter_parameter_values(name, **{param: value})
                kinds[param] = "float"
            except pymeshlab.PyMeshLabException:
                kinds[param] = "percentage"
        else:
            kinds[param] = _TYPE_KIND.get(type(value).__name__, "str")
    return kinds


def _edgelbp_kinds(name: str) -> dict[str, str]:
    """Parameter name -> kind for an edgeLBP filter, from its signature (annotation, default)."""
    kinds = {}
    for param in list(inspect.signature(FILTERS[name]).parameters.values())[1:]:
        hint = param.annotation if isinstance(param.annotation, str) else str(param.annotation)
        if "PercentageValue" in hint:
            kinds[param.name] = "length"
        elif hint in ("Any", "typing.Any"):
            kinds[param.name] = "query"
        else:
            fallback = _TYPE_KIND.get(type(param.default).__name__, "str")
            kinds[param.name] = _TYPE_KIND.get(hint, fallback)
    return kinds


def _number(text: str | None, what: str, integer: bool = False) -> float:
    if text is None:
        raise ValueError(f"{what} is missing")
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{what} {text!r} is not {kind}") from None
    if not math.isfinite(value):
        raise ValueError(f"{what} {text!r} is not finite")
    return value


def _value(rich: str, attrs: dict[str, str], kind: str) -> Any:
    """The python value of one Param, or ValueError saying what is wrong with it."""
    text = attrs.get("value")
    if rich == "RichBool":
        if text is None or text.lower() not in ("true", "false"):
            raise ValueError(f"value {text!r} is not true or false")
        return text.lower() == "true"
    if rich in ("RichInt", "RichMesh"):
        return int(_number(text, "value", integer=True))
    if rich == "RichEnum":
        index = int(_number(text, "value", integer=True))
        count = attrs.get("enum_cardinality")
        if count is not None and not 0 <= index < int(_number(count, "enum_cardinality", True)):
            raise ValueError(f"value {index} is not an index in 0..{int(count) - 1}")
        return index
    if rich in _KIND_TYPES["float"]:
        return _number(text, "value")
    if rich in _KIND_TYPES["percentage"]:
        length = _number(text, "value")
        if kind != "length":
            return pymeshlab.PureValue(length)
        low = _number(attrs.get("min", "0"), "min")
        high = _number(attrs.get("max", "100"), "max")
        if high <= low:
            raise ValueError(f"max {high:g} is not above min {low:g}")
        return pymeshlab.PercentageValue(100.0 * (length - low) / (high - low))
    if rich in _KIND_TYPES["str"]:
        if text is None:
            raise ValueError("value is missing")
        return text
    if rich == "RichColor":
        rgba = [int(_number(attrs.get(c, "255" if c == "a" else None), c, True)) for c in "rgba"]
        if not all(0 <= c <= 255 for c in rgba):
            raise ValueError(f"colour {rgba} is not in 0..255")
        return pymeshlab.Color(*rgba)
    if rich in _KIND_TYPES["point"]:
        return np.array([_number(attrs.get(c), c) for c in "xyz"])
    if rich in _KIND_TYPES["matrix"]:
        return np.array([_number(attrs.get(f"val{i}"), f"val{i}") for i in range(16)]).reshape(4, 4)
    raise ValueError(f"type {rich} is not supported")


def _untyped(kind: str, attrs: dict[str, str]) -> str:
    """The XML type of a Param without one (``<xmlparam>``, hand-written), from its kind."""
    if kind == "length":
        text = attrs.get("value", "")
        if text.endswith("%"):
            attrs["value"], attrs["min"], attrs["max"] = text[:-1], "0", "100"
            return "RichPercentage"
        return "RichFloat"
    if kind == "query":
        return "RichInt" if re.fullmatch(r"-?\d+", attrs.get("value", "")) else "RichString"
    return _KIND_TYPES[kind][0]


# ---------------------------------------------------------------------------------------------
# Reading


@dataclass
class _Element:
    tag: str
    attrs: dict[str, str]
    line: int
    children: list[_Element] = field(default_factory=list)


def _parse_xml(data: bytes, source: str) -> _Element:
    root: list[_Element] = []
    stack: list[_Element] = []
    parser = expat.ParserCreate()

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = _Element(tag, attrs, parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(element)
        stack.append(element)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise ScriptError(
            f"{source}:{exc.lineno}: not a well-formed filter script: "
            f"{expat.errors.messages[exc.code]} (column {exc.offset + 1})"
        ) from None
    if root[0].tag != "FilterScript":
        raise ScriptError(
            f"{source}:{root[0].line}: not a filter script: the root element is "
            f"<{root[0].tag}>, MeshLab's is <FilterScript>"
        )
    return root[0]


def _step(element: _Element, source: str) -> Step:
    """A checked Step from a <filter> (or <xmlfilter>) element; ScriptError if it cannot run."""
    where = f"{source}:{element.line}"
    given = element.attrs.get("name")
    if not given:
        raise ScriptError(f"{where}: <{element.tag}> has no name attribute")
    name = python_filter_name(given)
    if name is None:
        raise ScriptError(
            f"{where}: filter {given!r}: no such filter in PyMeshLab "
            f"{_pymeshlab_version()} or edgeLBP (pymeshlab.search('...') finds MeshLab's; "
            f"the edgeLBP filters are {', '.join(FILTERS)})"
        )
    label = given if given == name else f"{given} ({name})"
    if name in FILTERS:
        kinds = _edgelbp_kinds(name)
    else:
        try:
            kinds = _meshlab_kinds(name)
        except _PYMESHLAB_ERRORS as exc:
            raise ScriptError(
                f"{where}: filter {label!r}: PyMeshLab cannot list its parameters: "
                f"{_pymeshlab_message(exc)}"
            ) from None
    param_tag = "xmlparam" if element.tag == "xmlfilter" else "Param"
    params: dict[str, Any] = {}
    for child in element.children:
        at = f"{source}:{child.line}: filter {label!r}"
        if child.tag != param_tag:
            raise ScriptError(f"{at}: unexpected <{child.tag}> (a filter holds <{param_tag}>s)")
        attrs = dict(child.attrs)
        pname = _python_name(attrs.get("name", ""))
        if pname not in kinds:
            raise ScriptError(
                f"{at}: unknown parameter {attrs.get('name', '')!r} "
                f"(its parameters: {', '.join(kinds) or 'none'})"
            )
        if pname in params:
            raise ScriptError(f"{at}: parameter {attrs['name']!r} is given twice")
        kind = kinds[pname]
        rich = attrs.get("type") or _untyped(kind, attrs)
        if rich not in _KIND_TYPES[kind]:
            raise ScriptError(
                f"{at}: parameter {attrs['name']!r} has type {rich}, it takes "
                f"{' or '.join(_KIND_TYPES[kind])}"
            )
        try:
            params[pname] = _value(rich, attrs, kind)
        except ValueError as exc:
            raise ScriptError(f"{at}: parameter {attrs['name']!r}: {exc}") from None
    if name in FILTERS:
        try:
            _check_edgelbp_values(name, params)
        except EdgeLBPError as exc:
            raise ScriptError(f"{where}: filter {label!r}: {exc}") from None
    else:
        try:  # PyMeshLab's own check of the values (enum ranges, percentages), without running
            _scratch().filter_parameter_values(name, **params)
        except _PYMESHLAB_ERRORS as exc:
            raise ScriptError(
                f"{where}: filter {label!r}: PyMeshLab refuses the parameters: "
                f"{_pymeshlab_message(exc)}"
            ) from None
    return Step(name, params, element.line)


def _check_edgelbp_values(name: str, params: dict[str, Any]) -> None:
    """Refuse what an edgeLBP filter would refuse on any mesh, before the script runs."""
    from edgelbp._parameters import check_ring_parameters
    from edgelbp.descriptor import check_codes
    from edgelbp.distances import check_metric
    from edgelbp.locate import check_signal
    from edgelbp.radius import parse_radius
    from edgelbp.signals import CHANNEL_SIGNALS, SIGNALS

    defaults = inspect.signature(FILTERS[name]).parameters
    given = {key: params.get(key, defaults[key].default) for key in defaults if key != "self"}
    if "rings" in given:  # the colour filter has none: its samples=-1 reads the mesh's
        _, rings, _, _ = check_ring_parameters(
            1.0, given["rings"], given["samples"], given["holetolerance"]
        )
        if "ring" in given:
            _check_ring(given["ring"], rings)
    for key in ("radius", "window"):
        if key in given:
            parse_radius(given[key], key)
    signal = given.get("signal", "lightness")
    if signal not in SIGNALS and signal not in CHANNEL_SIGNALS:
        raise EdgeLBPError(
            f"unknown signal {signal!r}: use one of {', '.join([*SIGNALS, *CHANNEL_SIGNALS])}"
        )
    if name == "compute_scalar_by_edgelbp_pattern_distance_per_vertex":
        check_signal(signal)
    if "codes" in given:
        check_codes(given["codes"])
    if "pool" in given and given["pool"] not in ("auto", "all", "quiet"):
        raise EdgeLBPError(f"unknown pool {given['pool']!r}: use 'auto', 'all' or 'quiet'")
    if "metric" in given:
        check_metric(given["metric"])


def _pymeshlab_version() -> str:
    from importlib.metadata import version

    return version("pymeshlab")


def load_filter_script(path: str | os.PathLike[str]) -> list[Step]:
    """Read and check a MeshLab filter script, running nothing.

    Parameters
    ----------
    path : str or path-like
        A ``.mlx`` file as MeshLab or ``pymeshlab.MeshSet.save_filter_script`` writes it.

    Returns
    -------
    list of Step
        The filters in script order, with python names and python parameter values.

    Raises
    ------
    ScriptError
        An unreadable or malformed file, an unknown filter or parameter, or a value that does
        not parse or has the wrong type; the one-line message reads ``path:line: filter 'name':
        problem``.
    """
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ScriptError(f"{source}: cannot read the filter script: {exc.strerror}") from None
    root = _parse_xml(data, source)
    steps = []
    for element in root.children:
        if element.tag not in ("filter", "xmlfilter"):
            raise ScriptError(
                f"{source}:{element.line}: unexpected <{element.tag}> (a FilterScript holds "
                "<filter>s)"
            )
        steps.append(_step(element, source))
    return steps


def _pymeshlab_apply_filter() -> Any:
    """``MeshSet.apply_filter`` as PyMeshLab defines it (under the plugin's wrapper, if any)."""
    method = pymeshlab.MeshSet.apply_filter
    return getattr(method, "__wrapped__", method)


def meshset_apply_filter(self: pymeshlab.MeshSet, filter_name: str, **kwargs: Any) -> dict:
    """``MeshSet.apply_filter`` that knows the edgeLBP filters beside MeshLab's.

    ``ms.apply_filter("compute_scalar_by_edgelbp_per_vertex", rings=5)`` calls the edgeLBP
    filter (the same as ``ms.compute_scalar_by_edgelbp_per_vertex(rings=5)``) and returns its
    dict; every other name goes to PyMeshLab's own ``apply_filter``. An unknown parameter of an
    edgeLBP filter raises as PyMeshLab's filters do (a PyMeshLabException naming it).
    """
    function = FILTERS.get(filter_name)
    if function is None:
        return _pymeshlab_apply_filter()(self, filter_name, **kwargs)
    names = list(inspect.signature(function).parameters)[1:]
    for key in kwargs:
        if key not in names:
            raise FilterError(
                f"Failed to apply filter: {filter_name}\nDetails: Parameter {key} not found for "
                f"filter {filter_name}. Its parameters are: {', '.join(names)}"
            )
    return function(self, **kwargs)


def apply_filter_script(
    ms: pymeshlab.MeshSet, path: str | os.PathLike[str] | typing.Sequence[Step]
) -> list[dict[str, Any]]:
    """Run a MeshLab filter script, edgeLBP filters included, on a MeshSet, in script order.

    Every filter and parameter is checked first (:func:`load_filter_script`), so a script that
    names an unknown filter or parameter, or gives a value that does not parse, fails before
    any filter runs and leaves the MeshSet as it was. A filter that then fails while running
    raises with its line; the filters before it have run.

    A script holds filters only, as MeshLab's do; save the result afterwards
    (``edgelbp.plugin.save`` keeps the edgeLBP attributes, ``ms.save_current_mesh`` the rest).

    Parameters
    ----------
    ms : pymeshlab.MeshSet
    path : str, path-like, or a list of Step
        The ``.mlx`` file (or steps already read with :func:`load_filter_script`).

    Returns
    -------
    list of dict
        What each filter returned (an empty dict for MeshLab filters that return nothing).

    Raises
    ------
    ScriptError
        The script cannot run (before anything ran), or a filter failed (message with the line).
    """
    if isinstance(path, (str, os.PathLike)):
        source, steps = str(path), load_filter_script(path)
    else:
        source, steps = "filter script", list(path)
    results = []
    for number, step in enumerate(steps, start=1):
        try:
            results.append(meshset_apply_filter(ms, step.name, **step.params) or {})
        except _PYMESHLAB_ERRORS as exc:
            where = f"{source}:{step.line}" if step.line else f"{source}: step {number}"
            raise ScriptError(
                f"{where}: filter {step.name!r} failed: {_pymeshlab_message(exc)}"
            ) from None
    return results


# ---------------------------------------------------------------------------------------------
# Writing


def _single(value: Any) -> str:
    """The number of a PureValue or PercentageValue (a float32), in the fewest digits."""
    return str(np.float32(value.value()))


def _coords(names: typing.Sequence[str], values: Any, text: typing.Callable) -> dict[str, str]:
    return {n: text(v) for n, v in zip(names, list(values), strict=True)}


def _param_xml(name: str, value: Any, kind: str) -> str:
    """One <Param> element in MeshLab's form (floats written exactly: repr round-trips)."""
    attrs: dict[str, str] = {"name": name}
    if kind == "bool":
        attrs.update(type="RichBool", value=str(bool(value)).lower())
    elif kind in ("int", "query") and isinstance(value, (int, np.integer)):
        attrs.update(type="RichInt", value=str(int(value)))
    elif kind in ("str", "query"):
        attrs.update(type="RichString", value=str(value))
    elif kind == "float":
        attrs.update(type="RichFloat", value=repr(float(value)))
    elif isinstance(value, pymeshlab.PercentageValue):
        if kind != "length":
            raise ValueError(
                "a MeshLab percentage is written as a length in scripts: pass "
                "pymeshlab.PureValue(length)"
            )
        attrs.update(type="RichPercentage", value=_single(value), min="0", max="100")
    elif kind in ("percentage", "length") and isinstance(value, pymeshlab.PureValue):
        attrs.update(type="RichAbsPerc" if kind == "percentage" else "RichFloat")
        attrs.update(value=_single(value))
    elif kind == "length":
        attrs.update(type="RichFloat", value=repr(float(value)))
    elif kind == "color":
        rgba = value.to_array4() if isinstance(value, pymeshlab.Color) else value
        attrs.update(type="RichColor", **_coords("rgba", rgba, lambda v: str(int(v))))
    elif kind == "point":
        attrs.update(type="RichPosition", **_coords("xyz", value, lambda v: repr(float(v))))
    elif kind == "matrix":
        names = [f"val{i}" for i in range(16)]
        flat = np.asarray(value, dtype=np.float64).reshape(16)
        attrs.update(type="RichMatrix44f", **_coords(names, flat, lambda v: repr(float(v))))
    else:
        raise ValueError(f"{value!r} is not a {kind} value")
    return "  <Param " + " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items()) + "/>"


def save_filter_script(
    steps: typing.Iterable[Step | tuple[str, dict[str, Any]]], path: str | os.PathLike[str]
) -> Path:
    """Write filter steps, edgeLBP ones included, as a MeshLab filter script.

    Each step is a :class:`Step` or a ``(python name, parameters)`` pair, with parameters as
    ``ms.apply_filter`` takes them. Filters are written under their python names (MeshLab
    cannot run the edgeLBP ones anyway), parameters in MeshLab's XML types; an edgeLBP radius
    given as a PercentageValue stays a percentage (``RichPercentage``, min 0, max 100). A
    percentage parameter of a MeshLab filter is a length in a script, as MeshLab writes it: pass
    ``pymeshlab.PureValue(length)``. :func:`apply_filter_script` reads the file back. The file
    is written whole or not at all (a temporary file beside it, then ``os.replace``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ScriptError
        An unknown filter or parameter, a value of the wrong kind, or a folder that does not
        exist; nothing is written then.
    """
    out = Path(path)
    if isinstance(steps, pymeshlab.MeshSet):  # it iterates as meshes, which are no steps
        raise ScriptError(
            f"{out}: save_filter_script takes the steps to write, not a MeshSet: e.g. "
            "[('meshing_isotropic_explicit_remeshing', {}), "
            "('compute_scalar_by_edgelbp_per_vertex', {'rings': 5})]"
            " (ms.save_filter_script records the MeshLab filters the edgeLBP ones run inside, "
            "not the edgeLBP filters)"
        )
    lines = ["<!DOCTYPE FilterScript>", "<FilterScript>"]
    if isinstance(steps, str | bytes | Step):  # one step, or a name, where a list belongs
        steps = [steps]
    for number, step in enumerate(steps, start=1):
        pair = (step.name, step.params) if isinstance(step, Step) else step
        if not (
            isinstance(pair, tuple | list)
            and len(pair) == 2
            and isinstance(pair[0], str)
            and isinstance(pair[1], Mapping)
        ):
            raise ScriptError(
                f"{out}: step {number}: expected a Step or a (filter name, parameters dict) "
                f"pair, got {step!r}: e.g. [('compute_scalar_by_edgelbp_per_vertex', {{}})]"
            )
        name, params = pair
        where = f"{out}: step {number}: filter {name!r}"
        if python_filter_name(name) != name:
            raise ScriptError(f"{where}: no such filter (give its python name)")
        kinds = _edgelbp_kinds(name) if name in FILTERS else _meshlab_kinds(name)
        lines.append(f" <filter name={quoteattr(name)}>")
        for pname, value in params.items():
            if pname not in kinds:
                raise ScriptError(
                    f"{where}: unknown parameter {pname!r} (its parameters: {', '.join(kinds)})"
                )
            try:
                if kinds[pname] == "int" and isinstance(value, str) and name not in FILTERS:
                    # an enum by name, as apply_filter takes it: MeshLab's scripts hold the index
                    value = _scratch().filter_parameter_values(name, **{pname: value})[pname]
                lines.append(_param_xml(pname, value, kinds[pname]))
            except (*_PYMESHLAB_ERRORS, ValueError, TypeError) as exc:
                raise ScriptError(f"{where}: parameter {pname!r}: {exc}") from None
        lines.append(" </filter>")
    lines.append("</FilterScript>")
    if not out.resolve().parent.is_dir():
        raise ScriptError(f"{out}: the folder {out.parent} does not exist: create it first")
    atomic_write_text(out, "\n".join(lines) + "\n")
    return out
