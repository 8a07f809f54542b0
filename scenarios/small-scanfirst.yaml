# scan_first on small12: "a" drives east from (2,3) to (5,3) at 0.5 m/s (510 ms per
# cell) with a laser period of 85 ms, so every arrival (510, 1020, 1530 ms) falls on
# a scan instant. Arrivals fire before scans (DESIGN §6), so the scan at the arrival
# instant already sees the robot in its new cell: it is the fresh scan scan_first
# waits for, and "a" should decide at once (moves at 0, 510, 1020; DONE at 1530).
# "b" is parked far away (its goal is its start) so the scenario has two robots.

name: small-scanfirst
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.4
  speed: 0.5
  tolerance: 0
  scan_first: true
laser: {rate: 85, phase: 0}
robots:
  - {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}}
  - {id: b, start: {cell: [9, 9]}, goal: {cell: [9, 9]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
