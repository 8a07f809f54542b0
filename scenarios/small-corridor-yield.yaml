# Head-on in the corridor map (one planning lane, row y = 3, after inflation) where
# one robot yields: "west" (2,4) -> (11,2) and "east" (11,4) -> (2,2) meet as in
# corridor-headon (west waits in (5,3), east in (8,3), from 2290 ms), but east is
# patient (max_waiting_time 3000 ms) so west recovers first. Back-off choices 1 and
# 4 cells: backing 1 cell leaves west in the corridor, it finds no detour and ends
# STUCK there, in east's way, so east ends STUCK too; backing 4 cells takes west
# back into its start pocket (2,4), out of the lane, where it ends STUCK (the lane
# it was blocked in stays marked occupied: no detour) while east follows it out of
# the corridor and reaches its goal, DONE.

name: small-corridor-yield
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
recovery: {backoff_steps: [1, 4], max_replans: 2}
robots:
  - {id: west, start: {cell: [2, 4]}, goal: {cell: [11, 2]}}
  - {id: east, start: {cell: [11, 4]}, goal: {cell: [2, 2]}, max_waiting_time: 3000}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
