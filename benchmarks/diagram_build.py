"""What a diagram costs to build from its scenario: the plants and the wall time.

For an analytic Kelly diagram, a rendered one and a PUMA hybrid one (its task planned),
each round loads the scenario with a value no round had before (so nothing of it is
known yet: every check runs, every model is built) and builds the diagram; the rounds
go through the three cases in turn, so that the machine's drift falls on all of them.
Printed per case: the MultibodyPlants constructed for the robot's models (the diagram's
own plant is one more), and the median over the rounds of the wall time, beside the
median of loading the scenario alone (its part of it).

The script runs against whichever vservo is first on the path, so that another
checkout's can be timed the same way (its numbers beside these are what a change moved).
"""

import collections
import statistics
import time

from pydrake.multibody import plant as drake_plant

import vservo
from vservo.diagrams.puma_hybrid import MakeHybridDiagram, plan_hybrid_task
from vservo.diagrams.scenario import load_scenario
from vservo.systems.ch_projection import ch_parameters_from_camera

ROUNDS = 7


def hybrid(scenario):
    task = plan_hybrid_task(scenario, ch_parameters_from_camera(scenario.camera))
    return MakeHybridDiagram(scenario, task)


CASES = {
    "kelly analytic": ("kelly-circle", ["simulation.camera=analytic"], vservo.MakeKellyDiagram),
    "kelly rendered": ("kelly-circle", [], vservo.MakeKellyDiagram),
    "puma hybrid": ("puma-hybrid", ["simulation.camera=analytic"], hybrid),
}

PLANTS = collections.Counter()
"""MultibodyPlants constructed, counted by the wrapper below."""


def count_plants() -> None:
    """Count every MultibodyPlant constructed in Python from here on.

    vservo's robot models and file reads; the diagram's own plant, which Drake's
    ``AddMultibodyPlantSceneGraph`` constructs in C++, is one more in every case.
    """
    original = drake_plant.MultibodyPlant_[float].__init__

    def counting(self, *args, **kwargs):
        PLANTS["built"] += 1
        original(self, *args, **kwargs)

    drake_plant.MultibodyPlant_[float].__init__ = counting


def main() -> None:
    count_plants()
    for name, overrides, factory in CASES.values():   # imports and the process's caches
        factory(load_scenario(name, overrides))
    times = {case: [] for case in CASES}
    loads = {case: [] for case in CASES}
    plants = {}
    for k in range(ROUNDS):
        for case, (name, overrides, factory) in CASES.items():
            fresh = [*overrides, f"simulation.duration={3.0 + 0.01 * (k + 1)}"]
            PLANTS.clear()
            start = time.perf_counter()
            scenario = load_scenario(name, fresh)
            loaded = time.perf_counter()
            factory(scenario)
            end = time.perf_counter()
            times[case].append(end - start)
            loads[case].append(loaded - start)
            plants[case] = PLANTS["built"]
    print(f"{'diagram':16} {'models':>6} {'load + build (ms)':>18} {'of it, load (ms)':>17}")
    for case in CASES:
        print(f"{case:16} {plants[case]:6d} {1e3 * statistics.median(times[case]):18.1f} "
              f"{1e3 * statistics.median(loads[case]):17.1f}")


if __name__ == "__main__":
    main()
