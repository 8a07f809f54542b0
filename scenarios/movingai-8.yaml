# MovingAI MAPF benchmark: random-32-32-10 (32x32, 10% random obstacles), the first 8
# start/goal pairs of random-32-32-10-random-1.scen (robots r1..r8). Exercises the
# .map/.scen readers and a denser fleet than the thesis cases on a map nobody here drew.
# The .map has no scale, so the scenario gives 0.255 m/cell (the thesis resolution).
# Inflation is 0: a 0.2 m robot fits inside one 0.255 m cell, and MAPF benchmarks treat
# every '.' cell as passable (auto inflation would close most of this map).

name: movingai-8
map: {file: ../maps/random-32-32-10.map, resolution: 0.255}
defaults:
  length: 0.2
  width: 0.2
  speed: 0.5
laser: {rate: 140, phase: 0}
planner: {inflation: 0}
robots: {from_scen: ../maps/random-32-32-10-random-1.scen, count: 8}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
