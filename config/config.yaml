# pierpath workflow configuration. Every key is documented in config/README.md.
# Scenario entries inherit `defaults`; a scenario may override any of them.

defaults:
  trials: 10                 # independent runs per planner (the paper: 10)
  ga:
    population: 50           # section 3.1
    iterations: 50
    pc: 0.8                  # crossover probability
    pm: 0.2                  # mutation probability
  weights:
    length: 1.0              # ω1 of Eq. 5 (per metre)
    smoothness: 0.05         # ω2 of Eq. 5 (per unit of Eq. 7's cost)
  threshold_deg: 90          # flow rule: a move at ≥ this angle to a current ≥ vmax is infeasible

scenarios:
  grid20:
    table: 1
    title: "Static 20 × 20 grid map"
    map: config/maps/grid20.txt
    start: [1, 1]
    goal: [20, 20]

  grid30:
    table: 2
    title: "Static 30 × 30 grid map"
    map: config/maps/grid30.txt
    start: [1, 1]
    goal: [30, 30]
