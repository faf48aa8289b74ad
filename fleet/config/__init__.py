"""The fleet config: one YAML file describes a whole run.

``load_config(path)`` reads and validates a file into a frozen :class:`FleetConfig`. Validation is strict
so that a typo never silently becomes a default: unknown keys are rejected with a did-you-mean, a key
given twice is rejected (YAML would keep the last silently), wrong types and out-of-range values are
rejected, and the map is loaded to check that every configured start pose lies in free space and that
a random start (no ``start:`` given) has room (``sim.start_clearance_m``).
Numbers are read as YAML 1.2 reads them, so ``1e-3`` is a number, not a string.
``load_config(path, overrides)`` first applies ``PATH=VALUE`` overrides (``fleet run --set sim.seed=3``)
to the file's mapping, so they are validated by the same schema, and :func:`write_resolved` writes the
result as a file for the processes of a run. Every failure is one :class:`ConfigError` whose text is a single line naming
the file, the field and the fix, e.g.::

    configs/demo.yaml: robots[0].start: (1.00, 2.00) is inside a wall of configs/maps/a1_figure8.yaml; move it to free space

The package's modules, each importing only those before it (docs/architecture.md, "Maps and configs"):

- :mod:`~fleet.config.errors`: :class:`ConfigError`.
- :mod:`~fleet.config.schema`: the sections as frozen dataclasses, each setting declared once with
  :func:`setting` (default, bounds, words, help).
- :mod:`~fleet.config.validate`: the validator over the schema, did-you-mean, :func:`parse_config`.
- :mod:`~fleet.config.yamlio`: the YAML loader (YAML 1.2 numbers, duplicate keys), :func:`read_yaml`.
- :mod:`~fleet.config.overrides`: ``--set PATH=VALUE``, :func:`apply_overrides`.
- :mod:`~fleet.config.mapcheck`: the config against its map, random starts, the target's fair start.
- :mod:`~fleet.config.load`: :func:`load_config`, :func:`write_resolved`, :func:`to_dict`,
  :func:`dump_resolved`.

Import the names from ``fleet.config`` itself; the modules are how the package is kept, not an API.
"""

from fleet.config.errors import ConfigError
from fleet.config.load import dump_resolved, load_config, to_dict, write_resolved
from fleet.config.mapcheck import (
    GLOBAL_M2_PER_PARTICLE,
    check_against_map,
    global_particles_needed,
    random_start_clearance_m,
    random_starts,
)
from fleet.config.overrides import apply_overrides
from fleet.config.schema import (
    PIONEER_OFFSET_X_M,
    BodyConfig,
    CommsConfig,
    ControllerConfig,
    FaultsConfig,
    FiducialConfig,
    FleetConfig,
    LaserConfig,
    LoggingConfig,
    MapConfig,
    PoseConfig,
    ProcessFault,
    RobotConfig,
    SecurityConfig,
    SensorsConfig,
    SimConfig,
    TargetConfig,
    choices_of,
    default_of,
    setting,
    setting_values,
    view_every_ticks,
)
from fleet.config.validate import did_you_mean, parse_config
from fleet.config.yamlio import ConfigLoader, read_yaml

__all__ = [
    "GLOBAL_M2_PER_PARTICLE",
    "PIONEER_OFFSET_X_M",
    "BodyConfig",
    "CommsConfig",
    "ConfigError",
    "ConfigLoader",
    "ControllerConfig",
    "FaultsConfig",
    "FiducialConfig",
    "FleetConfig",
    "LaserConfig",
    "LoggingConfig",
    "MapConfig",
    "PoseConfig",
    "ProcessFault",
    "RobotConfig",
    "SecurityConfig",
    "SensorsConfig",
    "SimConfig",
    "TargetConfig",
    "apply_overrides",
    "check_against_map",
    "choices_of",
    "default_of",
    "did_you_mean",
    "dump_resolved",
    "global_particles_needed",
    "load_config",
    "parse_config",
    "random_start_clearance_m",
    "random_starts",
    "read_yaml",
    "setting",
    "setting_values",
    "to_dict",
    "view_every_ticks",
    "write_resolved",
]
