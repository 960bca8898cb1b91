"""Untrusted YAML files (a user's ``--config-dir``, ``--params``), checked before hydra or omegaconf reads them.

A config file is data. hydra's loader expands YAML aliases (a "billion laughs" file of anchors nested
a few levels deep takes minutes), raises multi-page tracebacks on syntax, reader or constructor errors,
and omegaconf resolves ``${oc.env:...}``/``${now:...}`` interpolations into the stored config. So every
file is first read here with PyYAML's event parser and composer — linear in the file size, aliases are
never expanded, nothing is constructed — and refused, with ``file:line:column`` and one line of reason,
when it has

* a syntax, encoding or reader error (a NUL byte), or is larger than :data:`MAX_FILE_BYTES`;
* an anchor or alias (``&a``/``*a``) or an explicit tag (``!!python/object``, ``!!str``);
* a duplicate key in a mapping;
* and, for a *system* (or *actuation*) file: a root that is not a non-empty mapping, or any ``${`` (an interpolation:
  system files are data; resolvers would put the environment, the clock or other files into artifacts).

Learned from PyYAML's documentation of its low-level ``parse``/``compose`` API (no code copied).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Iterator

import yaml


#: Largest config file read (bytes). The shipped system files are < 10 kB.
MAX_FILE_BYTES = 1_000_000
#: Most YAML files scanned in one config directory.
MAX_FILES = 2_000
#: Hydra's groups whose files are pure data (no interpolations allowed): the model and its actuator routing.
DATA_GROUPS: frozenset[str] = frozenset({"system", "actuation"})

#: What a system's (or an actuation's) ``name`` may be: it names the output folder ``outputs/<name>``.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when present: same events, faster


class ConfigError(ValueError):
    """A setting has the wrong type or value; the message names ``section.key`` and what is expected.

    (Defined here, the leaf of the config modules, and re-exported by :mod:`collocate.core.settings`.)
    """


class ConfigFileError(ConfigError):
    """A config file is malformed or uses a forbidden YAML feature; the message is ``file:line:col: why``."""


def _at(path: Path | str, mark: Any) -> str:
    """``file:line:column`` (1-based) of a PyYAML mark, or just the file."""
    if mark is None:
        return str(path)
    return f"{path}:{mark.line + 1}:{mark.column + 1}"


def _line_col(text: str, position: int) -> str:
    line = text.count("\n", 0, position) + 1
    return f"{line}:{position - (text.rfind(chr(10), 0, position) + 1) + 1}"


def _nodes(node: yaml.Node) -> Iterator[yaml.Node]:
    """Every node of a composed tree (no aliases are left, so it is a tree), iteratively."""
    stack = [node]
    while stack:
        current = stack.pop()
        yield current
        if isinstance(current, yaml.MappingNode):
            for key, value in current.value:
                stack.extend((value, key))
        elif isinstance(current, yaml.SequenceNode):
            stack.extend(reversed(current.value))


def read_yaml_text(path: Path) -> str:
    """The text of ``path`` after the checks of :func:`check_yaml_text` common to every config file."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigFileError(f"{path}: file of {size} bytes is larger than {MAX_FILE_BYTES} (not a config file?)")
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigFileError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigFileError(f"{path}: byte {exc.start}: not UTF-8 text") from None


def check_yaml_text(text: str, path: Path | str, data: bool) -> Any:
    """Check one config file's text and return its plain content (dicts, lists, scalars).

    Parameters
    ----------
    text : str
        The file's text.
    path : Path or str
        The file, for messages.
    data : bool
        A data file (a system): also refuse interpolations and a root that is not a non-empty mapping.

    Raises
    ------
    ConfigFileError
        ``file:line:column: reason`` for the first problem found (see the module docstring).
    """
    try:
        for event in yaml.parse(text, Loader=_LOADER):
            anchor = getattr(event, "anchor", None)
            if isinstance(event, yaml.AliasEvent):
                raise ConfigFileError(f"{_at(path, event.start_mark)}: YAML alias *{anchor} is not allowed "
                                      "(write the value out; aliases can expand exponentially)")
            if anchor is not None:
                raise ConfigFileError(f"{_at(path, event.start_mark)}: YAML anchor &{anchor} is not allowed "
                                      "(write the value out; aliases can expand exponentially)")
            tag = getattr(event, "tag", None)
            if tag is not None:
                raise ConfigFileError(f"{_at(path, event.start_mark)}: YAML tag {tag} is not allowed (plain values only)")
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise ConfigFileError(f"{_at(path, mark)}: {exc.problem or exc.context or 'YAML error'}") from None
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, str) else chr(int(exc.character))
        raise ConfigFileError(
            f"{path}:{_line_col(text, exc.position)}: character U+{ord(char):04X} is not allowed in YAML"
        ) from None
    except yaml.YAMLError as exc:  # any other PyYAML error: still one line
        raise ConfigFileError(f"{path}: {str(exc).splitlines()[0] if str(exc) else 'YAML error'}") from None
    if root is None:
        if data:
            raise ConfigFileError(f"{path}: the file is empty; a system file is a mapping (name, coordinates, ...)")
        return None
    for node in _nodes(root):
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key, _ in node.value:
                ident = key.value if isinstance(key, yaml.ScalarNode) else id(key)
                if ident in seen:
                    raise ConfigFileError(f"{_at(path, key.start_mark)}: duplicate key {ident!r}")
                seen.add(ident)
        elif data and isinstance(node, yaml.ScalarNode) and "${" in node.value:
            raise ConfigFileError(
                f"{_at(path, node.start_mark)}: interpolation {node.value[:60]!r} is not allowed in a system file "
                "(system files are data: write the value itself)"
            )
    if data and not (isinstance(root, yaml.MappingNode) and root.value):
        kind = "a list" if isinstance(root, yaml.SequenceNode) else "a single value" if isinstance(
            root, yaml.ScalarNode) else "an empty mapping"
        raise ConfigFileError(f"{_at(path, root.start_mark)}: the file is {kind}; a system file is a mapping "
                              "(name, coordinates, ...)")
    try:
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader; checked above: no aliases or tags
    except yaml.YAMLError as exc:  # e.g. a timestamp or number out of range
        raise ConfigFileError(f"{path}: {str(exc).splitlines()[0]}") from None


def load_config_file(path: Path, data: bool) -> Any:
    """:func:`check_yaml_text` of the file at ``path`` (size-capped, UTF-8)."""
    return check_yaml_text(read_yaml_text(path), path, data)


def check_config_dir(config_dir: Path) -> None:
    """Check every ``*.yaml`` under a user config directory before hydra reads any of them.

    Files of the groups in :data:`DATA_GROUPS` (``system/``, ``actuation/``) are checked as data files. A directory is
    checked whole (hydra may load any of its files through defaults lists and experiments), so one bad
    file stops the command with a message naming it.

    Raises
    ------
    ConfigFileError
        The first bad file (sorted by path), or more than :data:`MAX_FILES` files.
    """
    files = sorted(config_dir.rglob("*.yaml"))
    if len(files) > MAX_FILES:
        raise ConfigFileError(f"{config_dir}: more than {MAX_FILES} YAML files; is this a config directory?")
    for path in files:
        relative = path.relative_to(config_dir).parts
        load_config_file(path, data=len(relative) == 2 and relative[0] in DATA_GROUPS)


def reject_interpolations(tree: Any, where: str) -> None:
    """Raise when a section that must be data (``system``) holds a ``${...}`` string.

    Applied to the composed, unresolved config, so that an interpolation is refused wherever it came
    from (a file outside the checked directories, an override).
    """
    stack = [(tree, where)]
    while stack:
        node, at = stack.pop()
        if isinstance(node, dict):
            stack.extend((v, f"{at}.{k}") for k, v in node.items())
        elif isinstance(node, (list, tuple)):
            stack.extend((v, f"{at}[{i}]") for i, v in enumerate(node))
        elif isinstance(node, str) and "${" in node:
            raise ConfigFileError(f"{at}: interpolation {node[:60]!r} is not allowed (system configs are data)")


def folder_name_problem(name: object) -> str | None:
    """Why ``name`` cannot name a system (or an actuation routing), or None when it can.

    The name becomes the output folder ``outputs/<name>`` and is printed on every line of the stage
    summaries, so it is ``[A-Za-z0-9_.+-]`` (starting with a letter, digit or ``_``, at most 100
    characters) without ``..``: no absolute paths, no ``..`` or ``.`` folders, no control characters.
    """
    if not isinstance(name, str) or not name:
        return "is required (a text such as my_robot)"
    if NAME_PATTERN.fullmatch(name) is None or ".." in name:
        return (f"{name[:60]!r} is not allowed: use letters, digits and _ . + - (starting with a letter, digit or _, "
                "at most 100 characters, no '..')")
    return None
