r"""Import the authors' SCRIMMAGE mission files (``barrier-certs-fw``) as scenarios.

:func:`load_mission` maps a SCRIMMAGE runscript onto a :class:`~safewing.scenarios.Scenario`:

===================================================  ===============================================
mission                                              scenario
===================================================  ===============================================
``<run dt end start>``                               ``sim.dt``, ``sim.duration = end - start``
``<seed>``                                           ``sim.seed``
``Ds``, ``delta``, ``pct_offset``, ``sigma``,        ``barrier.d_safe``, ``delta``, ``margin``,
``beta``, ``straight_pct_offset``, ``calc_type``     ``sigma``, ``beta``, ``straight_speed_offset``,
                                                     ``kind``
``vel_min``, ``vel_max``, ``turn_rate_max`` (deg),   ``vehicle.v_min``, ``v_max``,
``velocity_z_max``                                   ``turn_rate_max_deg``, ``climb_rate_max``
``sensing_range`` (< 0: unlimited)                   ``sensing.range``
``alpha_coef``                                       ``alpha`` cubic gain
``centralized``                                      ``filter.mode``
``UnicycleControllerPoint`` (``gain``, ``l``)        ``nominal`` point (defaults 0.1, 1)
``<entity>`` ``x y z heading`` (deg), ``Wpt wpt``    ``[[aircraft]]`` position, heading, goal
===================================================  ===============================================

The parameters are those of the ``param_common`` set the ``UnicycleControllerBarrier``
controller references (attributes on the controller tag override them, as in SCRIMMAGE); an
``<entity entity_common="NAME">`` starts from ``<entity_common name="NAME">`` and its own tags
replace the common ones of the same name (all ``<controller>`` tags at once). ``z`` is taken as
given (``barrier_certs.xml`` flies its two aircraft at z = -1 and +1 m).

Semantics follow the authors' code (github ``esquires/barrier-certs-fw``, read for this
module): the barrier is wrapped into ``h~`` whenever ``calc_type`` is ``turn`` (so
``barrier.sensor_compatible = (calc_type == "turn")``; with an unlimited range ``h~ = h``); the
code converts ``delta`` with ``deg2rad`` before use, which ``authors_delta=True`` reproduces
(the default keeps the paper's delta in m^2). Parameters the code reads but never uses
(``time_delay_eta``), does not read (``d``, ``heading_angle``, ``offset_angle``,
``enable_robustness`` when false), uses for logging (``log_delay``) or only for the displayed
roll (``enable_roll``) are reported as ignored; ``clamp_actuators`` and ``enable_robustness``
set to true are refused, as are other motion models, controllers, autonomies or interactions,
2-D missions (``is_3d`` false), ``count`` other than 1, random initial positions
(``variance_*`` not 0) and anything this module does not know (it cannot tell whether an
unknown tag changes the dynamics). The authors' straight manoeuvre numbers SCRIMMAGE ids from 1
(speed ``(1 + offset id) v``), safewing's aircraft index from 0.

Everything that does not change the dynamics or the safety filter (GUI, camera, colours,
visual models, logging, metrics, ``SimpleCollision``, ``draw_*``, origins, ...) is returned in
a list of ignored names, each once: ``tag`` for a top-level tag,
``tag[Plugin]`` for a plugin tag, ``tag/@attribute`` for an attribute,
``param_common/key`` for a parameter, ``entity/tag`` for an entity tag and
``entity_common[name]`` for an unused ``entity_common``. A tag given twice where a mission has
one (``<run>``, ``<seed>``, a ``param_common`` or ``entity_common`` name, a parameter, an
entity's ``<x>``, ``<heading>``, ``<motion_model>``, ...) is refused, naming the tag: which copy
counts is ambiguous (an entity's ``<controller>`` list is the one repeated tag). Two readings that are not a plain
copy are reported there too: ``<delta>0</delta>`` is read as ``ZERO_DELTA`` (safewing's
h_turn needs delta > 0), noted as ``param_common/delta=0 (...)``.

Numbers are read as SCRIMMAGE reads them (``std::istringstream >> double``, its
``scrimmage::convert``): the leading number, so ``<x>1.0897247358851683,</x>`` (trailing comma,
``barrier_certs_example.xml``) is 1.0897247358851683; trailing commas, semicolons and spaces are
accepted, any other trailing text, or text without a leading number (SCRIMMAGE: 0), is refused.
``vel_min = 0`` is accepted with ``calc_type straight`` (the paper's Example 1 uses it) and
refused with ``turn``, whose evading circle needs an aircraft that cannot stop.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import ScenarioError
from .io import scenario_from_dict
from .schema import Scenario

__all__ = ["load_mission"]

# Top-level tags with no effect on dynamics or safety.
_IGNORED_TOP = {
    "background_color", "gui_update_period", "plot_tracks", "output_type", "show_plugins",
    "latitude_origin", "longitude_origin", "altitude_origin", "show_origin", "grid_spacing",
    "grid_size", "log_dir", "multi_threaded", "enable_screenshots", "camera", "scale",
    "full_screen", "window_width", "window_height", "display_progress", "stream_port",
    "stream_ip", "mission_name", "terrain", "create_video", "network", "show_fps",
}  # fmt: skip
_IGNORED_RUN_ATTRIBUTES = {
    "enable_gui", "network_gui", "start_paused", "time_warp", "window_width", "window_height",
    "full_screen", "show_fps",
}  # fmt: skip
_IGNORED_ENTITY_TAGS = {"team_id", "color", "health", "script_name", "visual_model", "visual_scale", "visual_rotate"}
_ZERO_ENTITY_TAGS = ("variance_x", "variance_y", "variance_z")
# Parameters without effect here: drawing, logging, and the ones the authors' code leaves unused.
_IGNORED_PARAMS = {
    "draw_h", "draw_paths", "draw_dist", "draw_sensor_range", "drawing_ids", "draw_traj",
    "log_delay", "time_delay_eta", "d", "heading_angle", "offset_angle", "enable_roll",
}  # fmt: skip
_MUST_BE_FALSE_PARAMS = ("enable_robustness", "clamp_actuators")
_REQUIRED_PARAMS = (
    "Ds", "vel_min", "vel_max", "turn_rate_max", "velocity_z_max", "calc_type", "sensing_range",
    "pct_offset", "beta", "delta", "alpha_coef", "centralized", "is_3d",
)  # fmt: skip
_NOMINAL_PARAMS = ("gain", "l")
_MAPPED_PARAMS = set(_REQUIRED_PARAMS) | {"sigma", "straight_pct_offset"} | set(_NOMINAL_PARAMS)
_IGNORED_WPT_ATTRIBUTES = {"draw_wpt", "gain", "wpt_size", "stop_thresh"}
_POINT, _BARRIER, _MOTION, _AUTONOMY = "UnicycleControllerPoint", "UnicycleControllerBarrier", "Unicycle", "Wpt"
#: The authors' numeric barrier parameters and the scenario file key each one sets (the import
#: and its error messages both read this table).
_PARAM_KEYS = {
    "Ds": "barrier.d_safe", "delta": "barrier.delta", "pct_offset": "barrier.margin",
    "sigma": "barrier.sigma", "beta": "barrier.beta", "straight_pct_offset": "barrier.straight_speed_offset",
    "vel_min": "vehicle.v_min", "vel_max": "vehicle.v_max", "turn_rate_max": "vehicle.turn_rate_max_deg",
    "velocity_z_max": "vehicle.climb_rate_max", "alpha_coef": "alpha.gain", "sensing_range": "sensing.range",
}  # fmt: skip
# Scenario key -> the mission tag it comes from (to point error messages at the XML).
_SOURCE_TAG = {key: tag for tag, key in _PARAM_KEYS.items()} | {
    "barrier.kind": "calc_type", "nominal.gain": "gain", "nominal.offset": "l", "sim.dt": "run dt",
    "sim.duration": "run end", "sim.seed": "seed",
}  # fmt: skip


# A decimal number as C++ streams read it (no inf, nan, hex or digit separators), and an integer.
_LEADING_NUMBER = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)")
_LEADING_INTEGER = re.compile(r"\s*([+-]?\d+)")
_SEPARATORS = " \t\r\n,;"


#: The delta a mission's ``<delta>0</delta>`` is read as, m^2 (``barrier_certs_example.xml``):
#: safewing's h_turn needs delta > 0; 1e-12 m^2 changes h by about 1e-12 m^2 / d, far below
#: anything a run resolves, and the substitution is reported in the returned list.
ZERO_DELTA = 1e-12


class _Ignored(list):
    def add(self, name: str) -> None:
        if name not in self:
            self.append(name)


def _text(element: ET.Element) -> str:
    return (element.text or "").strip()


def _leading(where: str, text: str, pattern: re.Pattern, convert, expected: str):
    """The number at the start of ``text`` as SCRIMMAGE reads it, refusing text it would misread.

    SCRIMMAGE converts parameters with ``std::istringstream(text) >> value``
    (``scrimmage::convert`` in ``ParseUtils.h``) and ``<run>`` attributes with ``std::stod``:
    both read the longest leading number and ignore the rest, so ``"1.0897247358851683,"`` (as
    ``barrier_certs_example.xml`` writes positions) is 1.0897247358851683. Trailing commas,
    semicolons and spaces are accepted for that reason; any other trailing text, or no number at
    all (which SCRIMMAGE silently reads as 0), is refused: it is more likely a mistake.
    """
    match = pattern.match(text)
    if match is None:
        raise ScenarioError(f"{where}: expected {expected}, got {text!r}")
    rest = text[match.end() :]
    if rest.strip(_SEPARATORS):
        raise ScenarioError(
            f"{where}: expected {expected}, got {text!r} (SCRIMMAGE would read {match.group(1)} and ignore {rest!r})"
        )
    return convert(match.group(1))


def _number(where: str, text: str) -> float:
    return _leading(where, text, _LEADING_NUMBER, float, "a number")


def _boolean(where: str, text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("true", "1"):
        return True
    if lowered in ("false", "0"):
        return False
    raise ScenarioError(f"{where}: expected true or false, got {text!r}")


def _integer(where: str, text: str) -> int:
    return _leading(where, text, _LEADING_INTEGER, int, "an integer")


def load_mission(path: str | Path, *, authors_delta: bool = False) -> tuple[Scenario, list[str]]:
    """Read a SCRIMMAGE mission of the authors' ``barrier-certs-fw`` code as a Scenario.

    Parameters
    ----------
    path : str or Path
        The mission XML file (e.g. ``barrier_certs_sensing.xml``).
    authors_delta : bool
        Use ``radians(delta)`` as the authors' code does (a degrees-to-radians slip);
        False (default): the paper's delta as given, m^2.

    Returns
    -------
    scenario : Scenario
        Named after the file stem.
    ignored : list of str
        The mission's tags, attributes and parameters that were not used because they do not
        change the dynamics or the safety filter, each once (see the module docstring).

    Raises
    ------
    ScenarioError
        Unreadable or malformed XML, a missing required tag, an unknown ``calc_type``, or a
        feature that changes the dynamics or the filter and is not supported; the message
        names the tag.
    """
    path = Path(path)
    label = path.name
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(f"{label}: malformed mission XML: {exc}") from exc
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read the mission file: {exc}") from exc
    if root.tag != "runscript":
        raise ScenarioError(f"{label}: expected a <runscript> root tag, got <{root.tag}>")
    ignored = _Ignored()
    for attribute in root.attrib:
        ignored.add(f"runscript/@{attribute}")

    run = None
    seed = None
    param_sets: dict[str, dict[str, str]] = {}
    commons: dict[str, ET.Element] = {}
    entities: list[ET.Element] = []
    interactions: list[ET.Element] = []
    _refuse_duplicates(root, ("run", "seed", "end_condition"), f"{label}: <runscript>")
    for kind in ("param_common", "entity_common"):
        _refuse_duplicates(root, (kind,), f"{label}: <runscript>", by_name=True)
    for element in root:
        tag = element.tag
        if tag == "run":
            run = element
        elif tag == "seed":
            seed = _integer(f"{label}: <seed>", _text(element))
        elif tag == "end_condition":
            if _text(element) != "time":
                raise ScenarioError(
                    f"{label}: <end_condition> {_text(element)!r} is not supported; expected 'time' (a fixed duration)"
                )
        elif tag == "param_common":
            name = element.get("name")
            if not name:
                raise ScenarioError(f"{label}: <param_common> without a name attribute")
            _refuse_duplicates(element, None, f"{label}: <param_common name={name!r}>")
            param_sets[name] = {child.tag: _text(child) for child in element}
        elif tag == "entity_common":
            name = element.get("name")
            if not name:
                raise ScenarioError(f"{label}: <entity_common> without a name attribute")
            commons[name] = element
        elif tag == "entity":
            entities.append(element)
        elif tag == "entity_interaction":
            plugin = _text(element)
            if plugin == "SimpleCollision":
                ignored.add("entity_interaction[SimpleCollision]")
            elif plugin == "BarrierCertCentralized":
                interactions.append(element)
            else:
                raise ScenarioError(
                    f"{label}: <entity_interaction> {plugin!r} is not supported (it may change the dynamics); "
                    "expected SimpleCollision or BarrierCertCentralized"
                )
        elif tag == "metrics":
            ignored.add(f"metrics[{_text(element)}]")
        elif tag in _IGNORED_TOP:
            ignored.add(tag)
        else:
            raise ScenarioError(
                f"{label}: <{tag}> is not known to safewing (cannot tell whether it changes the dynamics)"
            )

    if run is None:
        raise ScenarioError(f"{label}: missing required tag <run> (with dt and end)")
    sim: dict[str, Any] = {}
    for attribute in ("dt", "end"):
        if attribute not in run.attrib:
            raise ScenarioError(f"{label}: <run> is missing the required attribute {attribute!r}")
    start = _number(f"{label}: <run start>", run.get("start", "0"))
    sim["dt"] = _number(f"{label}: <run dt>", run.attrib["dt"])
    sim["duration"] = _number(f"{label}: <run end>", run.attrib["end"]) - start
    for attribute, value in run.attrib.items():
        if attribute in ("dt", "end", "start"):
            continue
        if attribute == "motion_multiplier" and _number(f"{label}: <run motion_multiplier>", value) == 1:
            ignored.add("run/@motion_multiplier")
        elif attribute in _IGNORED_RUN_ATTRIBUTES:
            ignored.add(f"run/@{attribute}")
        else:
            raise ScenarioError(f"{label}: <run> attribute {attribute}={value!r} is not supported")
    if seed is not None:
        sim["seed"] = seed

    if not entities:
        raise ScenarioError(f"{label}: missing required tag <entity> (no aircraft)")
    used_commons: set[str] = set()
    parsed: list[tuple[str, _Entity]] = []
    for index, entity in enumerate(entities, start=1):
        where = f"{label}: <entity> {index}"
        parsed.append((where, _entity(_inherit(entity, commons, used_commons, where), param_sets, ignored, where)))
    barrier_params, nominal = parsed[0][1].barrier_params, parsed[0][1].nominal
    for where, (params, entity_nominal, _) in parsed[1:]:
        for key in sorted(set(params) | set(barrier_params)):
            if params.get(key) != barrier_params.get(key):
                raise ScenarioError(
                    f"{where}: its barrier parameter <{key}> = {params.get(key)!r} differs from the first "
                    f"entity's {barrier_params.get(key)!r}; one scenario has one barrier"
                )
        if entity_nominal != nominal:
            raise ScenarioError(
                f"{where}: its {_POINT} gains {entity_nominal} differ from the first entity's {nominal}"
            )
    aircraft = [entity.aircraft for _, entity in parsed]
    for name in commons:
        if name not in used_commons:
            ignored.add(f"entity_common[{name}]")

    for key, value in barrier_params.items():
        if key in _MAPPED_PARAMS:
            continue
        if key in _MUST_BE_FALSE_PARAMS:
            if _boolean(f"{label}: <{key}>", value):
                raise ScenarioError(
                    f"{label}: <{key}> true is not supported (it changes the safety filter); expected false"
                )
            ignored.add(f"param_common/{key}")
        elif key in _IGNORED_PARAMS:
            ignored.add(f"param_common/{key}")
        else:
            raise ScenarioError(
                f"{label}: parameter <{key}> is not known to safewing (cannot tell whether it changes the dynamics)"
            )
    for key in _REQUIRED_PARAMS:
        if key not in barrier_params:
            raise ScenarioError(f"{label}: missing required parameter <{key}> of UnicycleControllerBarrier")
    p = barrier_params
    if not _boolean(f"{label}: <is_3d>", p["is_3d"]):
        raise ScenarioError(f"{label}: <is_3d> false: 2-D missions are not supported (safewing's model is 3-D)")
    calc_type = p["calc_type"]
    if calc_type not in ("turn", "straight"):
        raise ScenarioError(f"{label}: <calc_type> expected 'turn' or 'straight', got {calc_type!r}")
    if calc_type == "turn" and "sigma" not in p:
        raise ScenarioError(f"{label}: missing required parameter <sigma> (calc_type turn)")
    if calc_type == "straight" and "straight_pct_offset" not in p:
        raise ScenarioError(f"{label}: missing required parameter <straight_pct_offset> (calc_type straight)")
    centralized = _boolean(f"{label}: <centralized>", p["centralized"])
    _check_interactions(interactions, param_sets, p, centralized, label)

    data: dict[str, Any] = {
        "name": path.stem or "mission",
        "barrier": {"kind": calc_type, "sensor_compatible": calc_type == "turn", "eps": 0.0},
        "alpha": {"kind": "cubic"},
        "filter": {
            "mode": "centralized" if centralized else "decentralized",
            "weights": "identity",  # the authors' QP: unweighted, nominal unclipped
            "clip_nominal": False,
            "fallback": "hold",  # the authors' fallback: the evading manoeuvre
        },
        # Level flight and the nominal's own turn, as the authors.
        "nominal": {"kind": "point", "layer_spacing": 0.0, "approach": "direct", **nominal},
        "sim": sim,
        "aircraft": aircraft,
    }
    for tag, key in _PARAM_KEYS.items():
        if tag not in p:
            continue
        number = _number(f"{label}: <{tag}>", p[tag])
        if tag == "delta" and authors_delta:
            number = math.radians(number)
        if tag == "delta" and number == 0.0:
            number = ZERO_DELTA
            ignored.add(f"param_common/delta=0 (read as {ZERO_DELTA:g} m^2: safewing's h_turn needs delta > 0)")
        if tag == "sensing_range" and number < 0:
            number = math.inf  # the authors' "unlimited"
        section, _, name = key.partition(".")
        data.setdefault(section, {})[name] = number
    try:
        scenario = scenario_from_dict(data)
    except ScenarioError as exc:
        key = str(exc).split(":", 1)[0]
        source = f" (from the mission's <{_SOURCE_TAG[key]}>)" if key in _SOURCE_TAG else ""
        raise ScenarioError(f"{label}: {exc}{source}") from exc
    return scenario, list(ignored)


def _refuse_duplicates(parent: ET.Element, tags, where: str, *, by_name: bool = False) -> None:
    """Refuse a tag given twice where a mission has one (``tags`` None: every child tag), or,
    with ``by_name``, two ``tags`` of one ``name`` attribute: which copy counts is ambiguous."""
    seen: dict[Any, int] = {}
    for child in parent:
        if tags is not None and child.tag not in tags:
            continue
        key = (child.tag, child.get("name")) if by_name else child.tag
        seen[key] = seen.get(key, 0) + 1
    for key, count in seen.items():
        if count > 1:
            what = f"<{key[0]} name={key[1]!r}>" if by_name else f"<{key}>"
            raise ScenarioError(
                f"{where}: {what} appears {count} times; expected at most one (which copy counts is ambiguous)"
            )


def _inherit(entity: ET.Element, commons: dict[str, ET.Element], used: set[str], where: str) -> list[ET.Element]:
    """The entity's tags after entity_common inheritance (own tags replace common ones by name)."""
    for attribute in entity.attrib:
        if attribute != "entity_common":
            raise ScenarioError(f"{where}: attribute {attribute!r} is not supported")
    own = list(entity)
    name = entity.get("entity_common")
    if name is None:
        return own
    if name not in commons:
        raise ScenarioError(f"{where}: entity_common {name!r} is not defined; defined: {', '.join(commons) or 'none'}")
    used.add(name)
    own_tags = {child.tag for child in own}
    return [child for child in commons[name] if child.tag not in own_tags] + own


def _plugin_params(element: ET.Element, param_sets: dict[str, dict[str, str]], where: str) -> dict[str, str]:
    """SCRIMMAGE's plugin parameters: the referenced param_common set, then the tag's attributes."""
    params: dict[str, str] = {}
    reference = element.get("param_common")
    if reference is not None:
        if reference not in param_sets:
            raise ScenarioError(
                f"{where}: <{element.tag}> {_text(element)} references param_common {reference!r}, which is not defined"
            )
        params.update(param_sets[reference])
    params.update({key: value for key, value in element.attrib.items() if key != "param_common"})
    return params


class _Entity(NamedTuple):
    """One ``<entity>`` read: its barrier parameters, nominal gains and ``[[aircraft]]`` table."""

    barrier_params: dict[str, str]
    nominal: dict[str, float]
    aircraft: dict[str, Any]


def _entity(tags, param_sets, ignored: _Ignored, where: str) -> _Entity:
    """The barrier params, nominal gains and aircraft table of one entity."""
    counts: dict[str, int] = {}
    for element in tags:
        counts[element.tag] = counts.get(element.tag, 0) + 1
    for tag, count in counts.items():
        if count > 1 and tag != "controller":
            raise ScenarioError(
                f"{where}: <{tag}> appears {count} times; expected at most one (which copy counts is ambiguous)"
            )
    values: dict[str, str] = {}
    controllers: list[ET.Element] = []
    motion = autonomy = None
    for element in tags:
        tag = element.tag
        if tag in ("x", "y", "z", "heading", "count"):
            values[tag] = _text(element)
        elif tag == "controller":
            controllers.append(element)
        elif tag == "motion_model":
            motion = element
        elif tag == "autonomy":
            if autonomy is not None:
                raise ScenarioError(f"{where}: more than one <autonomy> is not supported")
            autonomy = element
        elif tag in _ZERO_ENTITY_TAGS:
            if _number(f"{where} <{tag}>", _text(element)) != 0.0:
                raise ScenarioError(
                    f"{where}: <{tag}> {_text(element)} (random initial position) is not supported; expected 0"
                )
            ignored.add(f"entity/{tag}")
        elif tag in _IGNORED_ENTITY_TAGS:
            ignored.add(f"entity/{tag}")
        else:
            raise ScenarioError(
                f"{where}: <{tag}> is not known to safewing (cannot tell whether it changes the dynamics)"
            )
    for tag in ("x", "y"):
        if tag not in values:
            raise ScenarioError(f"{where}: missing required tag <{tag}>")
    if "count" in values and _integer(f"{where} <count>", values["count"]) != 1:
        raise ScenarioError(
            f"{where}: <count> {values['count']} is not supported; expected 1 (one aircraft per <entity>)"
        )
    position = [_number(f"{where} <{tag}>", values.get(tag, "0")) for tag in ("x", "y", "z")]
    heading = _number(f"{where} <heading>", values.get("heading", "0"))

    if motion is None:
        raise ScenarioError(f"{where}: missing required tag <motion_model> (expected Unicycle)")
    if _text(motion) != _MOTION:
        raise ScenarioError(f"{where}: <motion_model> {_text(motion)!r} is not supported; expected {_MOTION!r}")
    _plugin_params(motion, param_sets, where)  # the reference must resolve
    for attribute in motion.attrib:
        if attribute != "param_common":
            ignored.add(f"entity/motion_model/@{attribute}")

    names = [_text(controller) for controller in controllers]
    if names != [_POINT, _BARRIER]:
        unknown = next((name for name in names if name not in (_POINT, _BARRIER)), None)
        problem = f"<controller> {unknown!r} is not supported" if unknown else f"<controller> list {names}"
        raise ScenarioError(f"{where}: {problem}; expected {_POINT} then {_BARRIER}")
    point_params = _plugin_params(controllers[0], param_sets, where)
    nominal = {"gain": 0.1, "offset": 1.0}  # the SCRIMMAGE plugin's defaults k = 0.1, l = 1
    if "gain" in point_params:
        nominal["gain"] = _number(f"{where} {_POINT} gain", point_params["gain"])
    if "l" in point_params:
        nominal["offset"] = _number(f"{where} {_POINT} l", point_params["l"])
    for attribute in controllers[0].attrib:
        if attribute not in ("param_common", "gain", "l"):
            ignored.add(f"entity/controller[{_POINT}]/@{attribute}")
    barrier_params = _plugin_params(controllers[1], param_sets, where)

    if autonomy is None:
        raise ScenarioError(f"{where}: missing required tag <autonomy> (expected Wpt with a wpt attribute)")
    if _text(autonomy) != _AUTONOMY:
        raise ScenarioError(f"{where}: <autonomy> {_text(autonomy)!r} is not supported; expected {_AUTONOMY!r}")
    wpt = _plugin_params(autonomy, param_sets, where)
    if "wpt" not in wpt:
        raise ScenarioError(f"{where}: <autonomy> Wpt is missing the required attribute 'wpt' (\"x,y,z\")")
    # Split like SCRIMMAGE's str2container: on commas, empty tokens skipped.
    goal = [_number(f"{where} <autonomy wpt>", part) for part in wpt["wpt"].split(",") if part.strip()]
    if len(goal) != 3:
        raise ScenarioError(f"{where}: <autonomy> wpt expected 3 comma-separated numbers, got {wpt['wpt']!r}")
    for attribute, value in autonomy.attrib.items():
        if attribute in ("wpt", "param_common"):
            continue
        if attribute == "exit_on_reaching_wpt":
            if _boolean(f"{where} <autonomy exit_on_reaching_wpt>", value):
                raise ScenarioError(f"{where}: <autonomy> exit_on_reaching_wpt true is not supported; expected false")
            ignored.add("entity/autonomy/@exit_on_reaching_wpt")
        elif attribute in _IGNORED_WPT_ATTRIBUTES:
            ignored.add(f"entity/autonomy/@{attribute}")
        else:
            raise ScenarioError(f"{where}: <autonomy> attribute {attribute}={value!r} is not supported")
    craft = {"position": position, "heading_deg": heading, "goal": goal}
    return _Entity(barrier_params, nominal, craft)


def _check_interactions(interactions, param_sets, barrier_params, centralized: bool, label: str) -> None:
    """The centralised QP runs in BarrierCertCentralized with its own parameters: they must agree."""
    if centralized and not interactions:
        raise ScenarioError(
            f"{label}: <centralized> true needs the <entity_interaction> BarrierCertCentralized, which is missing"
        )
    for element in interactions:
        params = _plugin_params(element, param_sets, f"{label}: <entity_interaction>")
        for key in sorted(_MAPPED_PARAMS - set(_NOMINAL_PARAMS)):
            if params.get(key) != barrier_params.get(key):
                raise ScenarioError(
                    f"{label}: <entity_interaction> BarrierCertCentralized parameter <{key}> = {params.get(key)!r} "
                    f"differs from UnicycleControllerBarrier's {barrier_params.get(key)!r}"
                )
