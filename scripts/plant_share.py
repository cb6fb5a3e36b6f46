"""The plants' own share of a four-valve trial's step (BENCHMARKS.md).

    OMP_NUM_THREADS=1 python scripts/plant_share.py METHOD [T] [--arm-control systems|fused]

Runs trial 0 of seed 0 on the default scene to ``T`` simulated seconds (default 8: the
remote hand grips valve 0), then, from that moment, times 1000 steps (CPU time) of each
world's MultibodyPlant alone (a fresh context with its time, state and parameters and
every input fixed to the value the diagram gives it) and 1000 steps of the whole diagram.
``--arm-control`` selects how the arms' controllers and torque guards are evaluated
(``BilateralTeleopConfig.arm_control``: ``systems``, the default, or ``fused``).
The plants alone bound the real-time factor that any speed-up of the rest (controllers,
guards, operator, link layer, loggers and the framework's per-step work) could reach.
Prints one JSON line.
"""

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def _cpu_us_per_step(simulator, seconds: float, time_step: float = 1e-3) -> float:
    """CPU microseconds per step of ``simulator`` over the next ``seconds``."""
    t = simulator.get_context().get_time()
    c0 = time.process_time()
    simulator.AdvanceTo(t + seconds)
    return (time.process_time() - c0) / (seconds / time_step) * 1e6


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", choices=["iterative", "nn", "direct"])
    ap.add_argument("t", nargs="?", type=float, default=8.0)
    ap.add_argument("--arm-control", choices=["systems", "fused"], default="systems")
    args = ap.parse_args(argv)
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import PortDataType

    from drake_teleop.tasks.valve import fits as valve_fits
    from drake_teleop.tasks.valve import scene as valve_scene
    from drake_teleop.tasks.valve import trial as trial_module
    from drake_teleop.tasks.valve import trials as valve_trials
    from drake_teleop.tasks.valve.trial import run_trial
    from drake_teleop.teleop import bilateral

    captured = {}
    make = bilateral.MakeBilateralTeleopDiagram

    def capture(*a, **k):
        handles = make(*a, **k)
        create = handles.create_simulator

        def create_and_keep():
            captured["sim"] = create()
            return captured["sim"]

        handles.create_simulator = create_and_keep
        captured["handles"] = handles
        return handles

    bilateral.MakeBilateralTeleopDiagram = capture
    # run_trial's module holds the name too.
    trial_module.MakeBilateralTeleopDiagram = capture
    scene = valve_scene.load_scene("default")
    trial = valve_trials.sample_trials(1, 0)[0]
    mapping, info = valve_fits.fit_mapping(args.method, valve_trials.perturb_scene(scene, trial))

    def hook(config):
        config.arm_control = args.arm_control

    run_trial(
        scene, args.method, trial, mapping=mapping, fit_info=info, t_max=args.t, config_hook=hook
    )
    sim = captured["sim"]
    root = sim.get_mutable_context()
    t0 = root.get_time()
    out = {"method": args.method, "t_s": t0, "arm_control": args.arm_control}
    for side in ("local", "remote"):
        plant = captured["handles"].diagram.GetSubsystemByName(f"{side}_plant")
        pc = plant.GetMyContextFromRoot(root)
        alone = plant.CreateDefaultContext()
        alone.SetTimeStateAndParametersFrom(pc)
        for i in range(plant.num_input_ports()):
            port = plant.get_input_port(i)
            if port.HasValue(pc):
                if port.get_data_type() == PortDataType.kAbstractValued:
                    port.FixValue(alone, port.EvalAbstract(pc))
                else:
                    port.FixValue(alone, port.Eval(pc))
        contacts = plant.get_contact_results_output_port().Eval(alone)
        s = Simulator(plant, alone)
        s.Initialize()
        out[f"{side}_plant_us"] = round(_cpu_us_per_step(s, 1.0))
        out[f"{side}_contacts"] = contacts.num_point_pair_contacts()
    out["diagram_us"] = round(_cpu_us_per_step(sim, 1.0))
    plants = out["local_plant_us"] + out["remote_plant_us"]
    out["plants_share"] = round(plants / out["diagram_us"], 3)
    out["rtf_bound_plants_only"] = round(1e3 / plants, 2)
    out["cpu_rtf_here"] = round(1e3 / out["diagram_us"], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
