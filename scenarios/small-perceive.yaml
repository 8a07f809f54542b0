# Perception of a moving robot on small12. "mover" crosses one diagonal cell, NE
# from (2,2) to (3,3), at 0.5 m/s: round(510*sqrt(2)) = 721 ms, so it is perceived
# in (2,2) while elapsed*2 < 721 (up to 360 ms) and in (3,3) from 361 ms. "watcher"
# creeps north along x = 9 (0.05 m/s, 5100 ms per cell) and keeps scanning it.
# phase "any": the tests pick the phases (watcher 80 ms: a scan at 360 ms; 81 ms: a
# scan at 361 ms) to look at both sides of the switch.

name: small-perceive
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.4
  tolerance: 0
laser: {rate: 140, phase: any}
robots:
  - {id: mover, start: {cell: [2, 2]}, goal: {cell: [3, 3]}, speed: 0.5}
  - {id: watcher, start: {cell: [9, 2]}, goal: {cell: [9, 4]}, speed: 0.05}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
