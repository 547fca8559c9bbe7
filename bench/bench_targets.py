"""The generated C on embedded cores, measured in an emulator: flash, stack, instructions per RK4 step.

    python bench/bench_targets.py            # the seed scenarios and the 4-device pyramid (~3 min)
    python bench/bench_targets.py --json out.json

For each case, `vscmg codegen --target` (vscmg.codegen.target.measure_target) on the Cortex-M4F in
float (its FPU is single precision), the Cortex-M7 in double (FPv5-D16), and, for scale, the M4F in
double (every double operation a soft-float call). Needs the 'embedded' extra. Prints the markdown
table of docs/embedding.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_codegen import cases  # noqa: E402

from vscmg.codegen import generate  # noqa: E402
from vscmg.codegen.functions import state_groups  # noqa: E402
from vscmg.codegen.target import TARGETS, measure_target  # noqa: E402
from vscmg.model.build import build_model  # noqa: E402

RUNS = (("cortex-m4f", True), ("cortex-m7", False), ("cortex-m4f", False))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--cases", nargs="*")
    args = ap.parse_args(argv)
    rows = []
    print("| case | target | precision | flash: model + API [KB] | linked image [KB] | stack of one step [B] "
          "| instructions per step (mean of 5; max) | us per step at the clock | soft-float double calls per step: "
          "own code / libm | final state against the host build (worst group) | against host double |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for scn in cases():
        if args.cases and scn.name not in args.cases:
            continue
        model = build_model(scn.spacecraft)
        groups = dict(state_groups(model.layout))
        with tempfile.TemporaryDirectory() as dbl, tempfile.TemporaryDirectory() as flt:
            generate(model, dbl, "vscmg", False, jacobians=False, functions=(), scenario=scn)
            generate(model, flt, "vscmg", True, jacobians=False, functions=(), scenario=scn)
            for target, float_ in RUNS:
                m = measure_target(flt if float_ else dbl, "vscmg", TARGETS[target], groups,
                                   scn.integrator.steps, reference_dir=Path(dbl) if float_ else None)
                m["case"] = scn.name
                rows.append(m)
                fb = m["flash_bytes"]
                vs_double = max(m["rel_diff_vs_host_double"].values()) if "rel_diff_vs_host_double" in m else None
                own = m["soft_double_calls_per_step_from_own_code"]
                print(f"| {scn.name} | {target} | {m['precision']} | {(fb['model'] + fb['api']) / 1024:.0f} "
                      f"| {fb['image'] / 1024:.0f} | {m['stack_step_bytes']} | {m['instructions_per_step']}; "
                      f"{m['instructions_per_step_max']} | {m['us_per_step_at_clock']:.0f} at {m['clock_mhz']:g} MHz "
                      f"| {own:.0f} / {m['soft_double_calls_per_step'] - own:.0f} "
                      f"| {max(m['rel_diff_vs_host'].values()):.1e} | "
                      f"{'' if vs_double is None else f'{vs_double:.1e}'} |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
