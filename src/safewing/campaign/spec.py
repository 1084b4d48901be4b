r"""The campaign file: encounter classes, a grid of overrides, draws, an unfiltered baseline.

A campaign file is TOML, read with :mod:`tomllib` (data only: nothing in it is evaluated, so a
file from someone else never runs code). Example (``campaigns/pairs.toml`` ships one)::

    name = "pairs"
    seed = 2026            # campaign seed: every draw is a function of (seed, class, draw)
    draws = 100            # random draws per class and grid point
    baseline = true        # also fly every draw without the filter (the unfiltered twin)
    batch = "auto"         # jobs per task (an integer, or "auto")

    [base]                 # scenario keys applied to every job (sections of scenario files)
    sim.duration = 60.0
    sensing.range = 350.0

    [[variants]]           # optional named sets of scenario keys, crossed with the grid
    name = "product"
    [[variants]]
    name = "paper"
    filter = { weights = "identity", clip_nominal = false }
    barrier = { eps = 0.0 }
    nominal = { layer_spacing = 0.0 }
    [[variants]]
    name = "mvp"
    method = "mvp"         # who avoids: "scenario" (default), "mvp", "orca", "orca-native", ...

    [grid]                 # dotted scenario keys -> lists of values, crossed with every class
    "sensing.range" = [330.0, 350.0]

    [[classes]]
    name = "pairs"
    generator = "pair"     # "pair" | "circle" | "box" (see safewing.campaign.encounters)
    crossing_angle_deg = { uniform = [0.0, 180.0] }
    miss_distance = { uniform = [-50.0, 50.0] }
    time_to_cpa = 30.0

A generator parameter is a fixed value, ``{ uniform = [low, high] }`` (floats),
``{ integers = [low, high] }`` (integers, both ends included) or ``{ choice = [a, b, ...] }``.
A variant with ``vehicle = { model = "jsbsim" }`` (and ``vehicle.jsbsim.KEY`` keys, the
``[vehicle.jsbsim]`` table) flies the same draws on JSBSim: the draws depend on the campaign
seed, the class and the draw only, so the kinematic variant and it are twins, which the report
pairs draw by draw (:func:`safewing.campaign.report.twin_statistics`). A variant's ``method``
makes its jobs fly another method of the one registry
(:data:`safewing.methods.METHODS`: BlueSky's MVP, RVO2's ORCA projected or native, safewing's
product defaults or the paper's settings forced over the scenario, ...) instead of the
scenario's own filter (``"scenario"``, the default, which may also be left out), on the same
aircraft, guidance, missions and flows; the unfiltered twin is the same for every method. A
grid point is a variant (default: one, unnamed) crossed with one value of every grid key (in
the order the keys are written, last key fastest). The expanded jobs are, for every class,
every grid point and every draw: the filtered job, then its unfiltered twin when ``baseline``.

Every key is validated when the file is read (unknown keys, wrong types, values out of range,
and every scenario key by building a scenario with it); an error is one
:class:`~safewing.errors.ScenarioError` line naming the dotted key, the value and what was
expected. :attr:`CampaignSpec.digest` is a SHA-256 of the file's data (not of its spelling,
comments or key order within tables), which a ledger records to refuse a folder of another
campaign.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..methods import METHODS, SCENARIO_METHOD
from ..scenarios import Scenario, scenario_from_dict
from ..scenarios.io import SECTION_CLASSES, override_value, toml_value
from ..scenarios.schema import is_number

__all__ = [
    "BATCH_AUTO",
    "CampaignSpec",
    "Distribution",
    "EncounterClass",
    "load_spec",
    "spec_from_dict",
    "spec_to_toml",
]

TOP_KEYS = ("name", "seed", "draws", "baseline", "batch", "base", "variants", "grid", "classes")
#: Keys of a grid point that are not scenario keys: the variant's name and its method.
PSEUDO_KEYS = ("variant", "method")
CLASS_KEYS = ("name", "generator")
#: Scenario sections a campaign may set (every section of a scenario file); the generator owns
#: the aircraft.
SCENARIO_SECTIONS = tuple(SECTION_CLASSES)
DISTRIBUTION_KINDS = ("uniform", "integers", "choice")
BATCH_AUTO = "auto"
#: Most jobs a campaign may expand to (each expanded job holds its resolved scenario in memory).
MAX_JOBS = 10**6
#: Most aircraft over all expanded jobs (about 2 kB each while the jobs are held in memory).
MAX_EXPANDED_AIRCRAFT = 2 * 10**7
#: Two far-apart aircraft used to validate base and grid keys before any generator runs.
_PROBE_AIRCRAFT = [
    {"position": [0.0, 0.0, 0.0], "heading": 0.0, "goal": [1000.0, 0.0, 0.0]},
    {"position": [0.0, 100000.0, 0.0], "heading": 0.0, "goal": [1000.0, 100000.0, 0.0]},
]


def _show(value: Any) -> str:
    return repr(list(value) if isinstance(value, tuple) else value)


# --------------------------------------------------------------------------- distributions


@dataclass(frozen=True)
class Distribution:
    """The law of one generator parameter.

    Parameters
    ----------
    kind : {"fixed", "uniform", "integers", "choice"}
        ``fixed``: always ``values[0]``; ``uniform``: a float uniform in ``[values[0],
        values[1])``; ``integers``: an integer uniform in ``[values[0], values[1]]``;
        ``choice``: one of ``values`` with equal probability.
    values : tuple
    key : str
        The dotted key in the campaign file, for messages.
    """

    kind: str
    values: tuple
    key: str = "parameter"

    def __post_init__(self) -> None:
        key, values = self.key, self.values
        if self.kind not in ("fixed", *DISTRIBUTION_KINDS):
            raise ScenarioError(f"{key}: expected one of 'fixed', {', '.join(map(repr, DISTRIBUTION_KINDS))}")
        if not isinstance(values, tuple) or not values:
            raise ScenarioError(f"{key}: expected at least one value, got {_show(values)}")
        if self.kind == "uniform":
            if len(values) != 2 or not all(is_number(v) and math.isfinite(v) for v in values):
                raise ScenarioError(f"{key}.uniform: expected [low, high] (2 finite numbers), got {_show(values)}")
            if not values[0] <= values[1]:
                raise ScenarioError(f"{key}.uniform: expected low <= high, got {_show(values)}")
            object.__setattr__(self, "values", (float(values[0]), float(values[1])))
        elif self.kind == "integers":
            if len(values) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in values):
                raise ScenarioError(f"{key}.integers: expected [low, high] (2 integers), got {_show(values)}")
            if not values[0] <= values[1]:
                raise ScenarioError(f"{key}.integers: expected low <= high, got {_show(values)}")
        elif self.kind == "fixed" and len(values) != 1:
            raise ScenarioError(f"{key}: expected one fixed value, got {_show(values)}")

    @classmethod
    def from_value(cls, key: str, value: Any) -> Distribution:
        """A distribution from a campaign file's value (a scalar, or a one-key table)."""
        if isinstance(value, Mapping):
            if len(value) != 1 or next(iter(value)) not in DISTRIBUTION_KINDS:
                raise ScenarioError(
                    f"{key}: expected a value or a table with one of the keys "
                    f"{', '.join(DISTRIBUTION_KINDS)}, got {dict(value)!r}"
                )
            kind, values = next(iter(value.items()))
            if not isinstance(values, list):
                raise ScenarioError(f"{key}.{kind}: expected a list of values, got {values!r}")
            return cls(kind, tuple(values), key)
        if isinstance(value, list):
            raise ScenarioError(f"{key}: expected a value or {{ choice = [...] }}, got the list {value!r}")
        return cls("fixed", (value,), key)

    def support(self) -> tuple:
        """Values that bound the law (ends of a range, every choice): what validation checks."""
        return self.values

    def draw(self, rng: np.random.Generator) -> Any:
        """One value. Exactly one draw from ``rng`` for a random law, none for ``fixed``."""
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "uniform":
            return float(rng.uniform(self.values[0], self.values[1]))
        if self.kind == "integers":
            return int(rng.integers(self.values[0], self.values[1], endpoint=True))
        return self.values[int(rng.integers(len(self.values)))]

    def to_data(self) -> Any:
        """The file spelling of this law."""
        return self.values[0] if self.kind == "fixed" else {self.kind: list(self.values)}


# --------------------------------------------------------------------------- classes


@dataclass(frozen=True)
class EncounterClass:
    """One encounter class: a generator and the laws of its parameters.

    Parameters
    ----------
    name : str
        Unique in the campaign (it seeds the class's draws).
    generator : str
        A name of :data:`safewing.campaign.encounters.GENERATORS`.
    parameters : tuple of (str, Distribution)
        Every parameter of the generator, in the generator's order (defaults filled in).
    """

    name: str
    generator: str
    parameters: tuple[tuple[str, Distribution], ...]

    def __post_init__(self) -> None:
        from .encounters import GENERATORS, parameter_table

        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise ScenarioError(
                f"classes.name: expected a non-empty name of letters, digits, '-', '_' or '.', got {self.name!r}"
            )
        table = parameter_table(self.generator, f"classes.{self.name}.generator")
        names = [name for name, _ in self.parameters]
        expected = list(table)
        if names != expected:
            raise ScenarioError(
                f"classes.{self.name}: expected the parameters {', '.join(expected)} of generator "
                f"{self.generator!r} in that order, got {', '.join(names)}"
            )
        for name, law in self.parameters:
            if not isinstance(law, Distribution):
                raise ScenarioError(f"classes.{self.name}.{name}: expected a Distribution, got {law!r}")
            check = table[name].check
            for value in law.support():
                check(f"classes.{self.name}.{name}", value)
        GENERATORS[self.generator].check_class(self)

    def law(self, name: str) -> Distribution:
        """The law of one parameter."""
        return dict(self.parameters)[name]

    def draw_parameters(self, rng: np.random.Generator) -> dict[str, Any]:
        """One draw of every parameter, in the generator's order (reproducible from ``rng``)."""
        return {name: law.draw(rng) for name, law in self.parameters}


# --------------------------------------------------------------------------- the spec


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign file.

    Parameters
    ----------
    name : str
    seed : int
        >= 0; with a class name and a draw index it determines the draw
        (:func:`safewing.campaign.encounters.draw_rng`).
    draws : int
        >= 1, random draws per class and grid point.
    baseline : bool
        Pair every draw with an unfiltered twin (``Job(filtered=False)``).
    batch : int or "auto"
        Jobs per executor task (:func:`safewing.campaign.driver.batch_size` for "auto").
    base : tuple of (str, value)
        Dotted scenario keys applied to every job, e.g. ``("sim.duration", 60.0)``.
    variants : tuple of (str, tuple of (str, value))
        Named sets of dotted scenario keys (and the pseudo-key ``method`` when the variant names
        one other than safewing's); ``()`` is one unnamed variant with no keys.
    grid : tuple of (str, tuple)
        Dotted scenario keys and their values; the grid is their cross product.
    classes : tuple of EncounterClass
    digest : str
        Hex SHA-256 of the file's data (see the module docstring).
    """

    name: str
    seed: int
    draws: int
    baseline: bool
    batch: int | str
    base: tuple[tuple[str, Any], ...]
    variants: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]
    grid: tuple[tuple[str, tuple], ...]
    classes: tuple[EncounterClass, ...]
    digest: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not self.name.isprintable():
            raise ScenarioError(f"name: expected a non-empty string without control characters, got {self.name!r}")
        for key, value, minimum in (("seed", self.seed, 0), ("draws", self.draws, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise ScenarioError(f"{key}: expected an integer >= {minimum}, got {value!r}")
        if not isinstance(self.baseline, bool):
            raise ScenarioError(f"baseline: expected true or false, got {self.baseline!r}")
        if self.batch != BATCH_AUTO and (
            isinstance(self.batch, bool) or not isinstance(self.batch, int) or self.batch < 1
        ):
            raise ScenarioError(f'batch: expected an integer >= 1 or "auto", got {self.batch!r}')
        if not self.classes:
            raise ScenarioError("classes: expected at least one [[classes]] table, got none")
        seen = set()
        for encounter in self.classes:
            if encounter.name in seen:
                raise ScenarioError(f"classes.name: expected distinct class names, got {encounter.name!r} twice")
            seen.add(encounter.name)
        names = [name for name, _ in self.variants]
        for name in names:
            if not isinstance(name, str) or not name or not name.isprintable():
                raise ScenarioError(
                    f"variants.name: expected a non-empty string without control characters, got {name!r}"
                )
        if len(set(names)) != len(names):
            raise ScenarioError(f"variants.name: expected distinct names, got {names!r}")
        for key, values in self.grid:
            if not values:
                raise ScenarioError(f"grid.{key}: expected a non-empty list of values, got []")
            if len(set(map(repr, values))) != len(values):
                raise ScenarioError(f"grid.{key}: expected distinct values, got {_show(values)}")
        for prefix, pairs in (("base", self.base), *((f"variants.{n}", p) for n, p in self.variants)):
            for key, value in pairs:
                _check_finite(f"{prefix}.{key}", value)
        for key, values in self.grid:
            for value in values:
                _check_finite(f"grid.{key}", value)
        if self.job_count > MAX_JOBS:
            raise ScenarioError(
                f"draws: expected a campaign of at most {MAX_JOBS} jobs, got {self.job_count} "
                f"({len(self.classes)} classes x {len(self.points())} grid points x {self.draws} draws"
                f"{' x 2 (unfiltered twins)' if self.baseline else ''}); split it into several campaigns"
            )
        aircraft = self.job_count // len(self.classes) * sum(_max_aircraft(c) for c in self.classes)
        if aircraft > MAX_EXPANDED_AIRCRAFT:
            raise ScenarioError(
                f"draws: expected at most {MAX_EXPANDED_AIRCRAFT} aircraft over all jobs, got {aircraft} "
                f"(about {aircraft * 2048 / 2**30:.3g} GiB while the jobs are expanded); "
                "use fewer draws, grid points or aircraft"
            )
        if not self.digest:
            object.__setattr__(self, "digest", _digest(self.to_data()))
        self._check_scenario_keys()

    # -- scenario keys ---------------------------------------------------------------

    def points(self) -> list[tuple[tuple[str, Any], ...]]:
        """The grid points, each a tuple of (dotted key, value) (a variant's keys first, with the
        pseudo-keys ``variant`` naming it and ``method`` when it has one); one empty point
        without variants and grid."""
        keys = [key for key, _ in self.grid]
        variants = self.variants or (("", ()),)
        points = []
        for name, pairs in variants:
            head = ((("variant", name),) if name else ()) + tuple(pairs)
            for values in itertools.product(*(values for _, values in self.grid)):
                points.append(head + tuple(zip(keys, values, strict=True)))
        return points

    def labels(self) -> list[str]:
        """A label per grid point (same order as :meth:`points`): the variant's name and the grid
        keys' values, ``(base)`` without variants and grid."""
        keys = [key for key, _ in self.grid]
        return [_label(point, keys) for point in self.points()]

    def frame(self, point: Sequence[tuple[str, Any]], aircraft: list[dict] | None = None) -> Scenario:
        """The scenario of a grid point (base keys, then the point's), with the given aircraft.

        Parameters
        ----------
        point : sequence of (str, value)
        aircraft : list of dict, optional
            ``[[aircraft]]`` tables; default two far-apart probe aircraft (a frame whose
            sections a generator reads).
        """
        data: dict[str, Any] = {"name": self.name}
        for key, value in (*self.base, *point):
            if key in PSEUDO_KEYS:
                continue
            section, _, leaf = key.partition(".")
            table, _, name = leaf.partition(".")
            if name:  # vehicle.jsbsim.KEY: a key of the [vehicle.jsbsim] table
                data.setdefault(section, {}).setdefault(table, {})[name] = value
            else:
                data.setdefault(section, {})[leaf] = value
        data["aircraft"] = aircraft if aircraft is not None else _PROBE_AIRCRAFT
        return scenario_from_dict(data, name=self.name)

    def _check_scenario_keys(self) -> None:
        single = [("base", self.base)]
        single += [(f"variants.{name}", pairs) for name, pairs in self.variants]
        single += [("grid", ((key, value),)) for key, values in self.grid for value in values]
        for prefix, pairs in single:
            for key, value in pairs:
                if key == "method" and prefix.startswith("variants."):
                    if not isinstance(value, str) or value not in METHODS:
                        raise ScenarioError(
                            f"{prefix}.method: expected one of {', '.join(map(repr, METHODS))}, got {value!r}"
                        )
                    continue
                section, dot, leaf = key.partition(".")
                nested = section == "vehicle" and leaf.startswith("jsbsim.") and leaf.count(".") == 1
                if section not in SCENARIO_SECTIONS or not dot or not leaf or ("." in leaf and not nested):
                    raise ScenarioError(
                        f"{prefix}.{key}: unknown key; expected 'section.key' with a section among "
                        f"{', '.join(SCENARIO_SECTIONS)}, or 'vehicle.jsbsim.key' (the class generator places "
                        "the aircraft)"
                    )
            try:
                self.frame(() if prefix == "base" else pairs)
            except ScenarioError as exc:
                raise ScenarioError(f"{prefix}.{exc}") from None
        for point in self.points():
            try:
                self.frame(point)
            except ScenarioError as exc:
                raise ScenarioError(f"grid point {_label(point)}: {exc}") from None

    # -- expansion -------------------------------------------------------------------

    @property
    def job_count(self) -> int:
        """Jobs the campaign expands to: classes x grid points x draws x (2 with a baseline)."""
        return len(self.classes) * len(self.points()) * self.draws * (2 if self.baseline else 1)

    def to_data(self) -> dict[str, Any]:
        """The file's data (every default explicit), JSON-ready; ``spec_from_dict`` reads it back."""
        return {
            "name": self.name,
            "seed": self.seed,
            "draws": self.draws,
            "baseline": self.baseline,
            "batch": self.batch,
            "base": dict(self.base),
            "variants": [{"name": name, **dict(pairs)} for name, pairs in self.variants],
            "grid": {key: list(values) for key, values in self.grid},
            "classes": [
                {"name": c.name, "generator": c.generator, **{k: law.to_data() for k, law in c.parameters}}
                for c in self.classes
            ],
        }


def _check_finite(key: str, value: Any) -> None:
    """Refuse NaN and infinities in a base, variant or grid value (JSON, hence the digest, has neither)."""
    if isinstance(value, Mapping):
        for name, item in value.items():
            _check_finite(f"{key}.{name}", item)
    elif isinstance(value, (list, tuple)):
        for item in value:
            _check_finite(key, item)
    elif isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(
            f'{key}: expected a finite number (or the string "inf" where a key allows it), got {value!r}'
        )


def _max_aircraft(encounter_class: EncounterClass) -> int:
    """The most aircraft a draw of the class can have (2 for a pair; flows: counted when drawn)."""
    if encounter_class.generator == "pair":
        return 2
    if encounter_class.generator in ("circle", "box"):
        return max(int(v) for v in encounter_class.law("count").support())
    return 1


def _label(point: Sequence[tuple[str, Any]], grid_keys: Sequence[str] | None = None) -> str:
    words = [f"{value}" if key == "variant" else f"{key}={value!r}" for key, value in point
             if key == "variant" or grid_keys is None or key in grid_keys]  # fmt: skip
    return " ".join(words) or "(base)"


def _digest(data: Mapping[str, Any]) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _flatten(table: Mapping[str, Any], prefix: str, where: str) -> list[tuple[str, Any]]:
    """Nested tables -> dotted keys (``[base] sim.duration = 60`` and ``"sim.duration" = 60`` agree)."""
    out = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            out.extend(_flatten(value, dotted, where))
        else:
            out.append((dotted, value))
    return out


def spec_from_dict(data: Mapping[str, Any]) -> CampaignSpec:
    """Validate the data of a campaign file (as :mod:`tomllib` returns it).

    Raises
    ------
    ScenarioError
        One line naming the dotted key, the value and what was expected.
    """
    from .encounters import parameter_table

    if not isinstance(data, Mapping):
        raise ScenarioError(f"campaign: expected a table of keys, got {data!r}")
    for key in data:
        if key not in TOP_KEYS:
            raise ScenarioError(f"{key}: unknown key; expected one of {', '.join(TOP_KEYS)}")
    for key in ("name", "draws", "classes"):
        if key not in data:
            raise ScenarioError(f"{key}: expected a value, got nothing (the key is missing)")
    for key in ("base", "grid"):
        if not isinstance(data.get(key, {}), Mapping):
            raise ScenarioError(f"{key}: expected a table of dotted scenario keys, got {data[key]!r}")
    base = tuple(_flatten(data.get("base", {}), "", "base"))
    grid = []
    for key, values in _flatten(data.get("grid", {}), "", "grid"):
        if not isinstance(values, list):
            raise ScenarioError(f"grid.{key}: expected a list of values, got {values!r}")
        grid.append((key, tuple(values)))
    variants_data = data.get("variants", [])
    if not isinstance(variants_data, list) or not all(isinstance(v, Mapping) for v in variants_data):
        raise ScenarioError(f"variants: expected a list of [[variants]] tables, got {variants_data!r}")
    variants = []
    for index, entry in enumerate(variants_data):
        entry = dict(entry)
        if "name" not in entry:
            raise ScenarioError(f"variants[{index}].name: expected a name, got nothing (the key is missing)")
        name = entry.pop("name")
        method = entry.pop("method", SCENARIO_METHOD)  # checked with the variant's keys (_check_scenario_keys)
        head = (("method", method),) if method != SCENARIO_METHOD else ()  # the default: digest and keys as before
        variants.append((name, head + tuple(_flatten(entry, "", "variants"))))
    classes_data = data["classes"]
    if not isinstance(classes_data, list) or not all(isinstance(c, Mapping) for c in classes_data):
        raise ScenarioError(f"classes: expected a list of [[classes]] tables, got {classes_data!r}")
    classes = []
    for index, entry in enumerate(classes_data):
        name = entry.get("name", f"class{index}")
        if "generator" not in entry:
            raise ScenarioError(
                f"classes.{name}.generator: expected a generator name, got nothing (the key is missing)"
            )
        table = parameter_table(entry["generator"], f"classes.{name}.generator")
        for key in entry:
            if key not in CLASS_KEYS and key not in table:
                raise ScenarioError(
                    f"classes.{name}.{key}: unknown key for generator {entry['generator']!r}; expected one of "
                    f"{', '.join((*CLASS_KEYS, *table))}"
                )
        parameters = tuple(
            (key, Distribution.from_value(f"classes.{name}.{key}", entry.get(key, parameter.default)))
            for key, parameter in table.items()
        )
        classes.append(EncounterClass(name, entry["generator"], parameters))
    return CampaignSpec(
        name=data["name"],
        seed=data.get("seed", 0),
        draws=data["draws"],
        baseline=data.get("baseline", True),
        batch=data.get("batch", BATCH_AUTO),
        base=base,
        variants=tuple(variants),
        grid=tuple(grid),
        classes=tuple(classes),
    )


def load_spec(source: str | Path) -> CampaignSpec:
    """Read and validate a campaign TOML file.

    Raises
    ------
    ScenarioError
        Missing or unreadable file, invalid TOML (file and line), or any invalid key.
    """
    path = Path(source)
    if not path.is_file():
        raise ScenarioError(f"campaign: expected a campaign .toml file, got {str(source)!r} (no such file)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the campaign file: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: invalid TOML: {exc}") from None
    return spec_from_dict(data)


def override_spec(
    spec: CampaignSpec,
    draws: int | None = None,
    overrides: Sequence[str] = (),
    classes: Sequence[str] = (),
    variants: Sequence[str] = (),
) -> CampaignSpec:
    """The campaign with another number of draws, ``"dotted.key=value"`` scenario keys in
    ``[base]``, or only some of its classes and variants.

    What ``safewing campaign run|check --draws N --set KEY=VALUE --class NAME --variant NAME``
    flies, so that any shipped spec can be tried small (``--draws 2 --set sim.duration=30``) or
    in part (``--class boxes --variant ideal``). The result is another campaign (its own
    digest): its jobs keep the keys of the same draws of the file's campaign when no key is set
    (a class's draws are seeded by its name, so choosing classes or variants keeps them). A value
    is read as a TOML value (``30``, ``"auto"``, ``[1, 2]``), else as a string, as
    ``safewing run --set`` reads it.

    Raises
    ------
    ScenarioError
        A malformed override, a key the grid or a variant sets (it would be shadowed there),
        an invalid key or value, ``draws < 1``, or a class or variant the campaign does not have.
    """
    data = spec.to_data()
    if draws is not None:
        data["draws"] = draws
    for option, chosen, entries in (("--class", classes, "classes"), ("--variant", variants, "variants")):
        if not chosen:
            continue
        known = [entry["name"] for entry in data[entries]]
        for name in chosen:
            if name not in known:
                raise ScenarioError(
                    f"{option}: expected one of the campaign's {entries} "
                    f"({', '.join(map(repr, known)) or 'none'}), got {name!r}"
                )
        data[entries] = [entry for entry in data[entries] if entry["name"] in chosen]
    shadowed = {key for key, _ in spec.grid} | {key for _, pairs in spec.variants for key, _ in pairs}
    for override in overrides:
        if not isinstance(override, str) or "=" not in override:
            raise ScenarioError(f"--set: expected 'dotted.key=value', got {override!r}")
        key, _, text = override.partition("=")
        key = key.strip()
        if key in shadowed:
            raise ScenarioError(
                f"--set {key}: the campaign's [grid] or [[variants]] sets this key for every job; "
                "expected a key outside them (edit the file to change a grid)"
            )
        data["base"][key] = override_value(text.strip())
    return spec_from_dict(data)


def spec_to_toml(spec: CampaignSpec) -> str:
    """A campaign file with every default explicit; :func:`load_spec` reads it to the same digest."""
    data = spec.to_data()
    lines = [f"# campaign {spec.name}: written by safewing (digest {spec.digest})"]
    lines += [f"{key} = {toml_value(data[key])}" for key in ("name", "seed", "draws", "baseline", "batch")]
    lines += ["", "[base]"]
    lines += [f"{toml_value(key)} = {toml_value(value)}" for key, value in data["base"].items()]
    for entry in data["variants"]:
        lines += ["", "[[variants]]"]
        lines += [f"{toml_value(key)} = {toml_value(value)}" for key, value in entry.items()]
    lines += ["", "[grid]"]
    lines += [f"{toml_value(key)} = {toml_value(value)}" for key, value in data["grid"].items()]
    for entry in data["classes"]:
        lines += ["", "[[classes]]"]
        for key, value in entry.items():
            if isinstance(value, dict):
                ((kind, values),) = value.items()
                lines.append(f"{key} = {{ {kind} = {toml_value(values)} }}")
            else:
                lines.append(f"{key} = {toml_value(value)}")
    return "\n".join(lines) + "\n"
