"""``report.md`` of ``safewing reproduce``: every number next to the paper's, differences explained."""

from __future__ import annotations

from pathlib import Path


def write_report(out: Path, sweep=None, twenty_numbers=None, example_numbers=None, elapsed=None) -> Path:
    """DIR/report.md: every number next to the paper's, and the differences explained."""
    lines = ["# safewing reproduction of Squires et al., ICRA 2021", ""]
    if elapsed is not None:
        lines += [f"Wall time of this reproduction: {elapsed:.0f} s.", ""]
    if sweep:
        diffs = [abs(r["difference_m"]) for r in sweep if r["difference_m"] != ""]
        lines += [
            "## Fig. 4: minimum separation against sensing range (head-on pair, h~, alpha = 0.1 h^3)",
            "",
            f"Largest |safewing - paper| over the {len(diffs)} ranges: {max(diffs):.4f} m. "
            f"Every minimum separation >= 5 m: {all(r['min_separation_m'] >= 5.0 for r in sweep)}.",
            "",
            "| R [m] | paper [m] | safewing h~ [m] | difference [m] | plain h_turn [m] | max omega step h~ [rad/s] |",
            "|---|---|---|---|---|---|",
        ]
        for r in sweep:
            paper = f"{r['paper_min_separation_m']:.4f}" if r["paper_min_separation_m"] != "" else "-"
            diff = f"{r['difference_m']:+.4f}" if r["difference_m"] != "" else "-"
            lines.append(
                f"| {r['sensing_range_m']:.4f} | {paper} | {r['min_separation_m']:.4f} | {diff} | "
                f"{r['plain_turn_min_separation_m']:.4f} | {r['max_command_step_omega']:.4f} |"
            )
        lines.append("")
    if twenty_numbers:
        lines += [
            "## Twenty aircraft, 1500 m circle, 120 s",
            "",
            "| sensing | min separation [m] | min barrier | infeasible | fallback |",
            "|---|---|---|---|---|",
        ]
        for label, s in twenty_numbers.items():
            cells = [label, f"{s['min_separation_m']:.3f}", f"{s['min_barrier']:.4f}"]
            cells += [s["infeasible_steps"], s["fallback_steps"]]
            lines.append("| " + " | ".join(str(c) for c in cells) + " |")
        lines += ["", "The paper reports that all vehicles keep safe distances (no number is given).", ""]
    if example_numbers:
        e1, e2 = example_numbers["example1"], example_numbers["example2"]
        lines += [
            "## Motivating examples (paper Section III)",
            "",
            "| quantity | paper | safewing |",
            "|---|---|---|",
            f"| Ex. 1: h_straight at start | >= 0 | {e1['h_at_start']:.3f} |",
            "| Ex. 1: h_straight at first detection | -D_s = -5 (at the head-on state) | "
            f"{e1['h_at_first_detection']:.3f} |",
            f"| Ex. 1: min separation, no filter | collision | {e1['min_separation_unfiltered_m']:.3f} m |",
            "| Ex. 1: min separation, h_straight filter with R = 350 m | not guaranteed | "
            f"{e1['min_separation_filtered_m']:.3f} m |",
            f"| Ex. 2: command jump at detection, plain h_turn (R = {e2['plain_range_m']:.2f} m) | jump | "
            f"{e2['plain_command_jump_at_detection']:.4f} |",
            f"| Ex. 2: command jump at detection, h~ (R = {e2['compatible_range_m']:.2f} m) | none | "
            f"{e2['compatible_command_jump_at_detection']:.2e} |",
            "",
        ]
    lines += [
        "## Differences from the paper and traps, with evidence",
        "",
        "- **R_min**: the paper prints R > 318.4; the exact value of eq. R_min_sensing is "
        "4 r + sqrt(D_s^2 + 4 delta) = 318.4168 m. The authors' scripts compute 318.4088 m with "
        "sqrt(D_s^2 - 4 delta) (a sign slip) and use it as the base of the sweep ranges, so the "
        "sweep's first range, 318.6588 m, is 0.242 m above the true minimum rather than 0.25 m.",
        "- **delta units**: the authors' C++ passes delta through a degrees-to-radians conversion "
        "(0.01 becomes 1.745e-4 m^2). safewing uses delta as the paper states (m^2) and offers the "
        "authors' value as an option for mission files (`--authors-delta`); the effect is below 1e-3 m here.",
        "- **1250 feet vs 1500 m**: the paper's text places the twenty aircraft 1250 feet (381 m) from "
        "the origin, which contradicts its own statement that they start out of sensing range (adjacent "
        "aircraft would be 120 m apart); the authors' mission file uses a 1500 m radius, as safewing does.",
        "- **Initial altitudes**: the committed two-aircraft mission has z = -1 and +1; the sweep was "
        "generated with z = 0 for both (the authors' run script rewrites the mission), as safewing's head-on scenario.",
        "- **Integration**: SCRIMMAGE integrates with RK4; safewing integrates the model exactly under a "
        "zero-order hold (the two differ by O(dt^5) per step).",
        "- **Sensing boundary**: the authors count a neighbour when its distance is < R; the paper's sensing "
        "set is d <= R, which safewing follows (no measurable effect).",
        "- **Stale neighbours**: the authors' code keeps a neighbour's row once it has been sensed; safewing "
        "builds rows only from pairs currently in range (with h~ a pair out of range contributes nothing).",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
