"""Reading a structure file: YAML -> validated :class:`StructureSpec`.

Every problem becomes one :class:`StructureError` whose message names the
file, the line where the YAML parser saw the offending entry, and the field in
dotted form (``tendons[3].nodes``), e.g.::

    thesis2d.yaml:31: tendons[3].nodes: node 13 is out of range (12 nodes)
"""

from __future__ import annotations

import difflib
import re
import hashlib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from tenscli.errors import StructureError
from tenscli.model.spec import StructureSpec
from tenscli.stdio import Input, open_input

Loc = tuple[str | int, ...]


@dataclass(frozen=True)
class LoadedSpec:
    """A validated structure file and where it came from."""

    spec: StructureSpec
    path: str
    sha256: str


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """A safe loader that rejects a key given twice in one mapping (PyYAML keeps the last silently).

    LibYAML's parser (``CSafeLoader``) where PyYAML has it: the pure-Python parser's cost per
    scalar dominates large files (README, "Generated structures and statics at size").
    """


class _Tree:
    """The YAML node tree of a text (for line numbers), composed only when an error needs one."""

    def __init__(self, text: str):
        self.text = text
        self._root: yaml.Node | None = None

    @property
    def root(self) -> yaml.Node | None:
        if self._root is None:
            self._root = yaml.compose(self.text, Loader=_UniqueKeyLoader)
        return self._root


#: An integer with more digits than this is refused: no field of a structure, plan or synth file needs more
#: than a few, every integer then fits numpy's int64 (node 2**63 overflowed in the topology check), and
#: Python's int() of a 5,000-digit string raises.
MAX_INTEGER_DIGITS = 18


def _construct_bounded_int(loader: _UniqueKeyLoader, node: yaml.ScalarNode) -> int:
    digits = sum(c.isdigit() for c in str(node.value))
    if digits > MAX_INTEGER_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"an integer of {digits} digits (at most {MAX_INTEGER_DIGITS})", node.start_mark)
    return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)


def _construct_unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, f"a mapping key must be a plain value, not a {'list' if isinstance(key_node, yaml.SequenceNode) else 'mapping'}",
                key_node.start_mark)
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"key '{key}' given twice (first on line {seen[key] + 1})", key_node.start_mark
            )
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping)
_UniqueKeyLoader.add_constructor("tag:yaml.org,2002:int", _construct_bounded_int)
# YAML 1.1 (PyYAML) reads 2.07e11 or 1e-3 as strings; read them as floats, as YAML 1.2 does.
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def format_loc(loc: Loc) -> str:
    """``('tendons', 3, 'nodes')`` -> ``'tendons[3].nodes'`` (indices as in the file, 0-based lists)."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _line_of(root: yaml.Node | None, loc: Loc) -> int | None:
    """1-based line of the YAML node at ``loc`` (or of its deepest existing parent)."""
    node, line = root, None
    for part in loc:
        if node is None:
            break
        line = node.start_mark.line + 1
        child = None
        if isinstance(node, yaml.MappingNode) and isinstance(part, str):
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.value == part:
                    child = value
                    line = key.start_mark.line + 1
                    break
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and part < len(node.value):
            child = node.value[part]
        node = child
    if node is not None:
        line = node.start_mark.line + 1
    return line


def _model_at(loc: Loc, root_model: type[BaseModel] = StructureSpec) -> type[BaseModel] | None:
    """The spec model that owns the mapping at ``loc``, for suggesting a misspelt key."""
    annotation: Any = root_model
    for part in loc:
        annotation = _unwrap(annotation, part)
        if annotation is None:
            return None
    annotation = _unwrap(annotation, None)
    return annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None


def _unwrap(annotation: Any, part: str | int | None) -> Any:
    """Step from ``annotation`` into field/item ``part`` (None: only strip Optional/Annotated)."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (typing.Union, types.UnionType):
            candidates = [a for a in typing.get_args(annotation) if a is not type(None)]
            annotation = candidates[0]
        else:
            break
    if part is None:
        return annotation
    origin = typing.get_origin(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel) and isinstance(part, str):
        field = annotation.model_fields.get(part)
        return field.annotation if field else None
    if origin is list and isinstance(part, int):
        return typing.get_args(annotation)[0]
    if origin is dict and isinstance(part, str):
        return typing.get_args(annotation)[1]
    return None


def _describe(error: dict[str, Any], root_model: type[BaseModel] = StructureSpec) -> tuple[Loc, str]:
    """A readable location and sentence for one pydantic error."""
    loc: Loc = tuple(error["loc"])
    kind = error["type"]
    if kind == "extra_forbidden":
        key = str(loc[-1])
        model = _model_at(loc[:-1], root_model)
        known = sorted(model.model_fields) if model else []
        close = difflib.get_close_matches(key, known, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else (f" (known keys: {', '.join(known)})" if known else "")
        return loc, f"unknown key '{key}'{hint}"
    if kind == "missing":
        return loc, "required key is missing"
    if kind == "model_type" or kind == "dict_type":
        return loc, f"expected a mapping of keys (got {_shown(error.get('input'))})"
    if kind in _BOUNDS:
        accepted = _accepted_range(loc, root_model)
        if accepted:
            return loc, f"must be {accepted} (got {error['input']!r})"
    message = error["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, ") :]
    if "input" in error and kind not in ("missing",) and not isinstance(error["input"], (dict, list)):
        message += f" (got {error['input']!r})"
    return loc, message


_BOUNDS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


def _shown(value: Any) -> str:
    """A short form of a YAML value in a message: lists and mappings by their kind."""
    if isinstance(value, list):
        return "a list"
    return repr(value) if not isinstance(value, str) or len(value) <= 40 else repr(value[:40] + "...")


def _accepted_range(loc: Loc, root_model: type[BaseModel]) -> str:
    """What a bounded number field accepts, e.g. ``in [1e-06, 10]`` or ``> 0``; "" if ``loc`` is no such field."""
    model = _model_at(loc[:-1], root_model)
    field = model.model_fields.get(loc[-1]) if model and isinstance(loc[-1], str) else None
    if field is None:  # an item of a list: its type says its range itself (tenscli.model.base.bounded)
        return ""
    bounds = {key: getattr(m, key) for m in field.metadata for key in ("gt", "ge", "lt", "le") if hasattr(m, key)}
    low = f"({bounds['gt']:g}" if "gt" in bounds else f"[{bounds['ge']:g}" if "ge" in bounds else ""
    high = f"{bounds['lt']:g})" if "lt" in bounds else f"{bounds['le']:g}]" if "le" in bounds else ""
    if low and high:
        return f"in {low}, {high}"
    signs = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    return " ".join(f"{signs[key]} {value:g}" for key, value in bounds.items())


def _syntax_error(path: str, exc: yaml.YAMLError) -> StructureError:
    """The message of a text that is no YAML, at its mark."""
    mark = getattr(exc, "problem_mark", None)
    where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else path
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return StructureError(f"{where}: YAML syntax error: {problem}")


def _error(path: str, tree: _Tree, loc: Loc, message: str) -> StructureError:
    try:
        line = _line_of(tree.root, loc) if loc else None
    except yaml.YAMLError as exc:  # the blocks read without the parser hid a syntax error elsewhere: that comes first
        return _syntax_error(path, exc)
    where = f"{path}:{line}" if line else path
    field = format_loc(loc)
    return StructureError(f"{where}: {field}: {message}" if field else f"{where}: {message}")


def _read(path: str | Path | Input, what: str) -> tuple[str, str, str]:
    """A file's text, SHA-256 and name for messages (``<stdin>`` for ``-``), or a StructureError naming it."""
    source = open_input(path, what)
    try:
        raw = source.file.read_bytes()
    except OSError as exc:
        raise StructureError(f"{source.name}: cannot read {what}: {exc.strerror}") from None
    try:
        return raw.decode("utf-8"), hashlib.sha256(raw).hexdigest(), source.name
    except UnicodeDecodeError:
        raise StructureError(f"{source.name}: not a UTF-8 text file") from None


#: A top-level key of the bulk lists, and one of their items: ``- [number, number, ...]`` with a comment.
_BULK_KEY = re.compile(r"^(nodes|tendons|bars):[ \t]*(?:#.*)?$")
_BULK_ITEM = re.compile(r"^( +)- \[([-+0-9.eE, \t]*)\][ \t]*(?:#.*)?$")  # YAML indents with spaces only
_LEADING_ZERO = re.compile(r"(?<![0-9.eE])[-+]?0[0-9]")  # YAML 1.1 reads 010 as octal: leave such files to it


def _bulk_lists(text: str) -> tuple[str, dict[str, list]]:
    """Take the plain-number blocks ``nodes``, ``tendons``, ``bars`` out of a YAML text, parsed.

    A block qualifies only when every item is a flow list of decimal numbers (what
    ``tenscli generate`` writes, and what people type); it is then read here, as YAML
    would read it (integers as int, other numbers as float), and left out of the text
    given to the YAML parser, whose per-scalar Python work dominates large files.
    Anything else -- anchors, tags, block lists, quoted numbers -- stays with the parser.
    The line numbers of messages come from the original text (:class:`_Tree`).
    """
    lines = text.split("\n")
    out, bulk, i = [], {}, 0
    while i < len(lines):
        key = _BULK_KEY.match(lines[i])
        if not key or key.group(1) in bulk:
            out.append(lines[i])
            i += 1
            continue
        j, items, indent = i + 1, [], None
        while j < len(lines) and (not lines[j].strip() or lines[j].lstrip().startswith("#") or lines[j][:1] in " \t"):
            item = _BULK_ITEM.match(lines[j])
            if item and indent in (None, item.group(1)):  # the entries of a block sequence share one indentation
                indent = item.group(1)
                items.append(item.group(2))
            elif lines[j].strip() and not lines[j].lstrip().startswith("#"):
                items = None
                break
            j += 1
        values = _numbers(items) if items else None
        if values is None:
            out.append(lines[i])
            i += 1
            continue
        bulk[key.group(1)] = values
        out.append(f"{key.group(1)}: []")
        out.extend("" for _ in range(i + 1, j))
        i = j
    return "\n".join(out), bulk


def _numbers(items: list[str]) -> list[list] | None:
    """``['1.5, 2', ...]`` -> ``[[1.5, 2.0], ...]``, or None if any entry is not a plain decimal number.

    A block without '.', 'e' or 'E' is read as integers (as YAML reads them), any other as floats
    (YAML would keep a bare ``2`` an int there; the validation turns it into the same float).
    Leading zeros (YAML 1.1 octal) and malformed numbers send the block back to the YAML parser.
    """
    import numpy as np

    joined = ",".join(items)
    if _LEADING_ZERO.search(joined):
        return None
    counts = [0 if not item.strip() else item.count(",") + 1 for item in items]
    tokens = joined.replace(",", " ").split()
    if len(tokens) != sum(counts):
        return None  # an empty entry such as [1, , 2]
    integers = not any(c in joined for c in ".eE")
    try:
        values = np.array(tokens, dtype=np.int64 if integers else float)
    except (ValueError, OverflowError):
        return None
    if not integers and not np.all(np.isfinite(values)):
        return None
    flat = values.tolist()
    rows, start = [], 0
    for count in counts:
        rows.append(flat[start:start + count])
        start += count
    return rows


def _parse(text: str, path: str, model: type[BaseModel], what: str) -> tuple[Any, _Tree]:
    """YAML text -> validated ``model`` instance and the YAML node tree (for line numbers, composed lazily)."""
    root = _Tree(text)
    try:
        plain, bulk = _bulk_lists(text)
        data = yaml.load(plain, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
        if isinstance(data, dict):
            data.update(bulk)
    except yaml.YAMLError as exc:
        raise _syntax_error(path, exc) from None
    if not isinstance(data, dict):
        raise StructureError(f"{path}: expected a mapping of keys ({what}) at the top level")
    try:
        return model.model_validate(data), root
    except ValidationError as exc:
        # A misspelt key also makes the right key "missing": report the misspelling first.
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        loc, message = _describe(errors[0], model)
        more = f" (+{len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
        raise _error(path, root, loc, message + more) from None


def _check_plan(plan, spec: StructureSpec, path: str, root, prefix: tuple) -> None:
    from tenscli.model.structure import Structure, TopologyProblem
    from tenscli.plan.check import check_plan

    try:
        check_plan(plan, Structure.from_spec(spec))
    except TopologyProblem as exc:
        raise _error(path, root, prefix + exc.loc, exc.message) from None


def parse_structure_text(text: str, path: str = "<string>") -> StructureSpec:
    """Parse and validate a structure file's text; raise :class:`StructureError` on any problem."""
    from tenscli.model.structure import TopologyProblem, check_topology

    spec, root = _parse(text, path, StructureSpec, "name, dimension, nodes, ...")
    try:
        check_topology(spec)
    except TopologyProblem as exc:
        raise _error(path, root, exc.loc, exc.message) from None
    if spec.plan is not None:
        _check_plan(spec.plan, spec, path, root, ("plan",))
    return spec


def load_structure(path: str | Path | Input) -> LoadedSpec:
    """Read, hash and validate a structure file (Section 2.2 topology and geometry rules); ``-`` reads stdin."""
    text, digest, name = _read(path, "structure file")
    return LoadedSpec(spec=parse_structure_text(text, name), path=name, sha256=digest)


@dataclass(frozen=True)
class LoadedPlan:
    """A validated plan and where it came from (a plan file, or the structure file's plan section)."""

    plan: Any
    path: str
    sha256: str


def load_plan(path: str | Path | Input, spec: StructureSpec) -> LoadedPlan:
    """Read and validate a separate plan file against the structure ``spec``; ``-`` reads stdin."""
    from tenscli.plan.spec import PlanSpec

    text, digest, name = _read(path, "plan file")
    plan, root = _parse(text, name, PlanSpec, "steps, shape, constraints, ...")
    _check_plan(plan, spec, name, root, ())
    return LoadedPlan(plan=plan, path=name, sha256=digest)


def load_synth(path: str | Path | Input):
    """Read and validate a synth file (weighting filters and controller options, Section 5.3.1); ``-`` reads stdin."""
    from tenscli.synth.spec import SynthSpec

    text, digest, name = _read(path, "synth file")
    spec, _ = _parse(text, name, SynthSpec, "configuration, measurement, filters, ...")
    return spec, digest


@dataclass(frozen=True)
class LoadedFile:
    """A validated YAML file of any tenscli model, with what later checks need to name a line of it."""

    value: Any
    path: str
    sha256: str
    tree: _Tree

    def error(self, loc: Loc, message: str) -> StructureError:
        """The one-line error ``FILE:LINE: field: message`` of the entry at ``loc`` (a path of keys and indices)."""
        return _error(self.path, self.tree, loc, message)


def load_model(path: str | Path | Input, model: type[BaseModel], what: str) -> LoadedFile:
    """Read and validate a YAML file as ``model`` (file:line errors as for structure files); ``-`` reads stdin."""
    text, digest, name = _read(path, what)
    value, tree = _parse(text, name, model, what)
    return LoadedFile(value, name, digest, tree)



def read_yaml(text: str) -> Any:
    """A YAML text read as tenscli reads its files (numbers such as 2.07e11 as floats, a key given twice an error)."""
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
