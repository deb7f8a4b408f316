"""The bounds on what Flap will try, each with its reason (README, "Limits").

Every one is far above every shipped preset and every recorded run (docs/runs): the
largest of those fly 20 s at the study's 1/240 s step, with 20 hidden units and
40 × 3 × 2 = 240 flights a generation. A setting beyond a limit is refused before
any work starts, naming the limit; without them a preset could ask for a flight
that never ends, or memory the computer does not have.
"""

from .schema import Limit

LIMITS = {
    "duration": Limit(600.0, "ten minutes of flight, 30 times the study's 20 s: every genome flies it every "
                      "generation, and it is the longest flight a bake keys (animation.bake)"),
    "physics_steps": Limit(1_000_000, "physics steps a flight, duration / control_step × substeps; the "
                           "study's flight takes 4,800 (144,000 at the longest duration), and every flight of "
                           "every generation takes them all"),
    "hidden_units": Limit(1000, "50 times the study's 20: a genome has over 20,000 genes at 1,000, and "
                          "every flight evaluates that network 60 times a second"),
    "flights_per_generation": Limit(2000, "50 times the study's 40: each flight holds its own simulation (a "
                                    "population of 10,000 used 2.2 GB and had not finished its first "
                                    "generation after 15 minutes)"),
    "initial_range": Limit(1000.0, "genes are the network's weights and gains; the study draws them in "
                           "±3, and at ±1,000 every neuron is already saturated"),
    "blx_alpha": Limit(10.0, "crossover widens the parents' interval by α of its length each side: the "
                       "study's 0.5; at 10 a child is 21 intervals wide, no longer its parents' child"),
}
