"""
Loading an authors' SCRIMMAGE mission
=====================================

The authors' reference code (``esquires/barrier-certs-fw``) runs in the SCRIMMAGE simulator from
XML mission files. :func:`safewing.scenarios.load_mission` reads such a mission as a scenario
(the barrier parameters of its ``param_common``, the aircraft of its ``entity`` tags, the
decentralised or centralised interaction) and lists what it ignored because it does not change
the dynamics or the filter (GUI settings, visual models, ...). The command line does the same:
``safewing run MISSION.xml --out DIR`` and ``safewing convert MISSION.xml --out FILE.toml``.

Below, a small three-aircraft mission in the authors' format is written on the fly: a
decentralised run with a 330 m sensor where three aircraft converge on one point.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import safewing as sw
from safewing.plots import plot_paths, plot_separation
from safewing.scenarios import load_mission, to_toml

ENTITY = """  <entity entity_common="fixed_wing">
    <x>{x}</x> <y>{y}</y> <z>0.00</z> <heading>{heading}</heading>
    <autonomy gain="1" wpt="{gx},{gy},0">Wpt</autonomy>
  </entity>
"""
MISSION = """<runscript name="three converging aircraft">
  <run dt="0.005" end="30.0" start="0.0" />
  <end_condition>time</end_condition>
  <entity_interaction collision_range="-1" order="0" startup_collision_range="-1">SimpleCollision</entity_interaction>
  <metrics param_common="params">BarrierCertMetrics</metrics>
  <seed>1</seed>
  <param_common name="params">
    <Ds>5.0</Ds> <turn_rate_max>13</turn_rate_max> <vel_max>25</vel_max> <vel_min>15</vel_min>
    <velocity_z_max>3.9</velocity_z_max> <calc_type>turn</calc_type> <centralized>false</centralized>
    <sensing_range>330.0</sensing_range> <pct_offset>0.1</pct_offset> <straight_pct_offset>0.01</straight_pct_offset>
    <beta>0.5</beta> <sigma>1.0</sigma> <delta>0.01</delta> <alpha_coef>0.1</alpha_coef> <is_3d>True</is_3d>
  </param_common>
  <entity_common name="fixed_wing">
    <count>1</count>
    <motion_model param_common="params">Unicycle</motion_model>
    <controller param_common="params">UnicycleControllerPoint</controller>
    <controller param_common="params">UnicycleControllerBarrier</controller>
  </entity_common>
{entities}</runscript>
"""
aircraft = [(-300.0, 0.0, 0.0, 300.0, 0.0), (150.0, 260.0, -60.0, -150.0, -260.0), (150.0, -260.0, 60.0, -150.0, 260.0)]
entities = "".join(ENTITY.format(x=x, y=y, heading=h, gx=gx, gy=gy) for x, y, h, gx, gy in aircraft)

with tempfile.TemporaryDirectory() as folder:
    path = Path(folder) / "three_converging.xml"
    path.write_text(MISSION.format(entities=entities), encoding="utf-8")
    scenario, ignored = load_mission(path)

print(f"{scenario.name}: {scenario.count} aircraft, R = {scenario.sensing.range} m, mode {scenario.filter.mode}")
print("ignored:", ", ".join(ignored) or "nothing")

# %%
# The scenario file it corresponds to (what ``safewing convert`` writes), first lines:
print("\n".join(to_toml(scenario).splitlines()[:12]))

# %%
# Fly it like any scenario.
result = sw.simulate(sw.resolve(scenario), record_every=20)
print(f"closest approach {sw.summarize(result)['min_separation_m']:.3f} m")
fig, (ax_paths, ax_sep) = plt.subplots(1, 2, figsize=(10, 4.5))
plot_paths(ax_paths, result)
plot_separation(ax_sep, result)
fig.tight_layout()
