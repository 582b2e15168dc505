"""edgeLBP filters for PyMeshLab.

Importing this package (or ``edgelbp.plugin``) adds the edgeLBP filters to
``pymeshlab.MeshSet``, the way PyMeshLab binds its own filters::

    import pymeshlab
    import edgelbp.plugin

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh("fragment.ply")
    out = ms.compute_scalar_by_edgelbp_per_vertex(radius=pymeshlab.PercentageValue(2.0))
    ms.compute_color_from_scalar_per_vertex()
    edgelbp.plugin.save(ms, "fragment_lbp.ply")  # every edgelbp_* attribute, and the quality

:func:`print_filter_list` and :func:`print_filter_parameter_list` list the filters and their
parameters as ``pymeshlab.print_filter_list`` and ``pymeshlab.print_filter_parameter_list`` do.
``ms.apply_filter("compute_scalar_by_edgelbp_per_vertex", ...)`` works as for MeshLab's filters,
and :func:`apply_filter_script` runs MeshLab filter scripts (``.mlx``) that name edgeLBP filters.
"""

from __future__ import annotations

import inspect

import pymeshlab

from .filter_script import (
    ScriptError,
    Step,
    apply_filter_script,
    load_filter_script,
    meshset_apply_filter,
    save_filter_script,
)
from .filters import (
    FILTERS,
    FilterError,
    compute_color_by_edgelbp_per_vertex,
    compute_scalar_by_edgelbp_pattern_distance_per_vertex,
    compute_scalar_by_edgelbp_per_vertex,
    get_edgelbp_distance_matrix,
    save,
)

__all__ = [
    "FilterError",
    "compute_color_by_edgelbp_per_vertex",
    "compute_scalar_by_edgelbp_pattern_distance_per_vertex",
    "compute_scalar_by_edgelbp_per_vertex",
    "get_edgelbp_distance_matrix",
    "save",
    "filter_list",
    "print_filter_list",
    "print_filter_parameter_list",
    "register",
    "ScriptError",
    "Step",
    "apply_filter_script",
    "load_filter_script",
    "save_filter_script",
]


def register(cls: type = pymeshlab.MeshSet) -> None:
    """Bind every edgeLBP filter as a method of ``cls`` (done on import; idempotent).

    ``cls.apply_filter`` is wrapped so that it dispatches the edgeLBP names to the plugin and
    every other name to PyMeshLab's own (kept as ``cls.apply_filter.__wrapped__``);
    ``pymeshlab.print_filter_parameter_list`` likewise, so that MeshLab's way of asking for a
    filter's parameters works for the edgeLBP filters too.
    """
    for name, function in FILTERS.items():
        setattr(cls, name, function)
    original = getattr(cls.apply_filter, "__wrapped__", cls.apply_filter)
    meshset_apply_filter.__wrapped__ = original
    cls.apply_filter = meshset_apply_filter
    printer = pymeshlab.print_filter_parameter_list
    _print_meshlab_parameters.__wrapped__ = getattr(printer, "__wrapped__", printer)
    pymeshlab.print_filter_parameter_list = _print_meshlab_parameters


def _print_meshlab_parameters(filter_name: str) -> None:
    """``pymeshlab.print_filter_parameter_list`` that knows the edgeLBP filters too."""
    if filter_name in FILTERS:
        print_filter_parameter_list(filter_name)
    else:
        _print_meshlab_parameters.__wrapped__(filter_name)


def filter_list() -> list[str]:
    """Names of the edgeLBP filters."""
    return list(FILTERS)


def _format_default(value: object) -> str:
    kind = type(value).__name__
    if kind == "PercentageValue":
        return f"{value.value():g}%"
    if kind == "PureValue":
        return f"{value.value():g}"
    return repr(value)


def _type_name(annotation: object) -> str:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    return text.replace("pymeshlab.", "").replace(" | ", " or ")


def parameter_list(filter_name: str) -> list[tuple[str, str, str]]:
    """(name, type, default) of each parameter of a filter.

    Raises
    ------
    FilterError
        For an unknown filter name.
    """
    if filter_name not in FILTERS:
        raise FilterError(
            f"Filter {filter_name} not found. The edgeLBP filters are: {', '.join(FILTERS)}"
        )
    signature = inspect.signature(FILTERS[filter_name])
    return [
        (p.name, _type_name(p.annotation), _format_default(p.default))
        for p in list(signature.parameters.values())[1:]
    ]


def print_filter_list() -> None:
    """Print the edgeLBP filters with the first line of their description."""
    for name, function in FILTERS.items():
        summary = (function.__doc__ or "").strip().splitlines()[0]
        print(f"{name}: {summary}")


def print_filter_parameter_list(filter_name: str) -> None:
    """Print the parameters of an edgeLBP filter with their types and default values."""
    rows = parameter_list(filter_name)
    print(
        "Please note: the radius can be a PercentageValue (of the bounding-box diagonal of\n"
        "each mesh) or an absolute length (a float or a PureValue)."
    )
    print(f"{filter_name} filter - list of parameter names:")
    for name, kind, default in rows:
        print(f"\t{name} : {kind} = {default}")


register()
