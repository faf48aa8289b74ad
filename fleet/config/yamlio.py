"""Reading YAML for the config: YAML 1.2 numbers, and a key given twice is an error.

:class:`ConfigLoader` is PyYAML's safe loader reading ``1e-3`` as a number (YAML 1.1 reads it as a
string); :func:`read_yaml` parses with it and rejects a key that a mapping gives twice (PyYAML would keep
the last one silently), naming both lines. Config files, ``--set`` values and experiment files are
read with it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from fleet.config.errors import ConfigError
from fleet.config.schema import join_path

#: YAML 1.2 floats that YAML 1.1 (PyYAML's resolver) reads as strings: an exponent without a dot or without
#: a sign (1e-3, 1E-3, 5e2, 1.5e3, .5e3). Dotted forms without an exponent (0.5, .5, 5.) it already reads.
_FLOAT_EXPONENT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


#: libyaml's parser where PyYAML was built with it (its wheels are): the same nodes, marks and values as
#: the pure-Python one, several times faster, in every process of a run (each reads the run's config)
SafeLoader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: what libyaml says of a document nested deeper than it follows (the pure-Python parser recurses)
_TOO_DEEP = "exceeded maximum nesting depth"


class ConfigLoader(SafeLoader):  # type: ignore[misc,valid-type]
    """PyYAML's safe loader that also reads YAML 1.2 exponent floats (``1e-3``, ``5E2``) as numbers.

    A subclass, so the global ``yaml.SafeLoader`` is untouched. Fleet configs are read with it
    (see :func:`read_yaml`, which also rejects duplicate keys) and so are ``--set`` values. Its parser
    is libyaml's where PyYAML has it (:data:`SafeLoader`), the resolver and constructor PyYAML's own.
    """


ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_EXPONENT, list("-+0123456789."))

_MERGE_TAG = "tag:yaml.org,2002:merge"


def _check_duplicates(node: yaml.Node, path: str, source: str, seen: set[int]) -> None:
    """Raise ConfigError at the first key that appears twice in one mapping (PyYAML keeps the last one)."""
    if id(node) in seen:  # an alias of a node already walked (or a recursive one)
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        first_line: dict[tuple[str, str], int] = {}
        for key_node, value_node in node.value:
            sub = path
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != _MERGE_TAG:
                key = (key_node.tag, key_node.value)
                sub = join_path(path, key_node.value)
                line = key_node.start_mark.line + 1
                if key in first_line:
                    raise ConfigError(
                        source,
                        sub,
                        f"duplicate key '{key_node.value}' at line {line} (first at line {first_line[key]})",
                        f"keep one '{key_node.value}:' and merge the two into it",
                    )
                first_line[key] = line
            _check_duplicates(value_node, sub, source, seen)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, f"{path}[{i}]", source, seen)


def read_yaml(text: str, source: str | Path) -> Any:
    """Parse YAML text with :class:`ConfigLoader`; a duplicate key raises ConfigError naming it.

    ``source`` names the file in the error. YAML syntax errors propagate as ``yaml.YAMLError``.
    """
    loader = ConfigLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_duplicates(node, "", str(source), set())
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        if exc.problem != _TOO_DEEP:
            raise
        raise _too_deep(source) from None
    except RecursionError:
        raise _too_deep(source) from None
    finally:
        loader.dispose()


def _too_deep(source: str | Path) -> ConfigError:
    return ConfigError(
        source, "", "nested deeper than the YAML reader can follow", "write it with fewer levels of nesting"
    )
