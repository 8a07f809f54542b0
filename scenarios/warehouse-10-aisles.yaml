# Ten robots working the aisles of the warehouse map (41x30, 0.255 m/cell): two per
# aisle, a leader and a follower six cells behind, both heading east at 0.5 m/s.
# A scale case for the engines: the robots share lanes but never meet head-on, so
# the run is one deterministic path that the checkers must follow to its horizon.
# (warehouse-10.yaml is the congested counterpart: everyone crosses everyone.)
name: warehouse-10-aisles
map: ../maps/warehouse.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.4
  speed: 0.5
  max_waiting_time: 1500
  tolerance: 2
laser: {rate: 140, phase: 0}
recovery: {backoff_steps: [1, 2, 3], max_replans: 2}
robots:
  - {id: a1, start: {pixel: [2, 8]}, goal: {pixel: [2, 38]}}
  - {id: b1, start: {pixel: [2, 2]}, goal: {pixel: [2, 32]}}
  - {id: a2, start: {pixel: [7, 8]}, goal: {pixel: [7, 38]}}
  - {id: b2, start: {pixel: [7, 2]}, goal: {pixel: [7, 32]}}
  - {id: a3, start: {pixel: [12, 8]}, goal: {pixel: [12, 38]}}
  - {id: b3, start: {pixel: [12, 2]}, goal: {pixel: [12, 32]}}
  - {id: a4, start: {pixel: [17, 8]}, goal: {pixel: [17, 38]}}
  - {id: b4, start: {pixel: [17, 2]}, goal: {pixel: [17, 32]}}
  - {id: a5, start: {pixel: [22, 8]}, goal: {pixel: [22, 38]}}
  - {id: b5, start: {pixel: [22, 2]}, goal: {pixel: [22, 32]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
