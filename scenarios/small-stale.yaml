# A stale scan on small12: "runner" drives east along y = 3 from (2,3) to (6,3);
# "cutter" starts at (4,2) facing east, turns north (90 deg, 250 ms) and moves into
# (4,3), its goal, from 250 to 760 ms. At 510 ms the runner arrives in (3,3) and
# decides at once (parallel mode) on its scan of 420 ms, which still shows the
# cutter in (4,2) (it is perceived in (4,3) only from 250 + 255 = 505 ms): the lane
# looks free and the runner drives into (4,3) as well. Hand computation: collision
# at 510 + (760 - sqrt(252400))/2 = 638.803 ms (crossing/merge, same target cell).
# With scan_first: true the runner would wait for the 560 ms scan and stop.

name: small-stale
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.4
  speed: 0.5
  tolerance: 0
laser: {rate: 140, phase: 0}
robots:
  - {id: runner, start: {cell: [2, 3]}, goal: {cell: [6, 3]}}
  - {id: cutter, start: {cell: [4, 2]}, goal: {cell: [4, 3]}, start_heading: 0}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
