# Two robots meet head-on in the corridor map (14x7, 0.255 m/cell). After inflation
# the corridor is a single lane (image row 3, cols 3-10), so they cannot pass: this
# exercises WAITING, max_waiting_time, backing off towards a room and replanning with
# the blocked lane marked occupied (whether anyone gets through, or a robot ends
# STUCK, is what the checker decides). Each robot starts in a room pocket and ends in
# the opposite room's other pocket. Cells are (x, y), y up (image row 3 is y = 3).
# tolerance 0: with 2 cells a robot would stop, DONE, in the corridor mouth.
# Outcome: both wait from 2290 ms, recover together and back off; the lane they were
# blocked in is the corridor itself, so no detour exists and both end STUCK, for
# every back-off choice (small-corridor-yield.yaml shows one robot getting through).

name: corridor-headon
map: ../maps/corridor.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.4
  speed: 0.5
  max_waiting_time: 1500
  tolerance: 0
laser: {rate: 140, phase: 0}
recovery: {backoff_steps: [1, 2, 3], max_replans: 2}
robots:
  - {id: west, start: {cell: [2, 4]}, goal: {cell: [11, 2]}}
  - {id: east, start: {cell: [11, 4]}, goal: {cell: [2, 2]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
