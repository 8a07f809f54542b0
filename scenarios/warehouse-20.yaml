# Warehouse scale benchmark (20 robots) on maps/warehouse.yaml: 41x30 cells, 0.255 m,
# two banks of shelves with 3-cell aisles, so after inflation every aisle is one lane
# (image rows 2, 7, 12, 17, 22, 27; cols 2, 20, 38). Robots start on the west side
# (end aisle col 2, and col 5 of four lanes) and their goals are on the east side (end aisle col 38, and col 35 of four lanes),
# in reversed row order so that routes change lanes and meet in the cross aisle
# (col 20) and the end aisles. Exercises route-tree size, many pairwise interactions
# and engine scaling; the outcome (waits, recoveries, STUCK) is for the checker to tell.
# Coordinates are image pixels (row, col).

name: warehouse-20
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
  - {id: r1, start: {pixel: [2, 2]}, goal: {pixel: [27, 38]}}
  - {id: r2, start: {pixel: [4, 2]}, goal: {pixel: [25, 38]}}
  - {id: r3, start: {pixel: [5, 2]}, goal: {pixel: [24, 38]}}
  - {id: r4, start: {pixel: [7, 2]}, goal: {pixel: [22, 38]}}
  - {id: r5, start: {pixel: [9, 2]}, goal: {pixel: [20, 38]}}
  - {id: r6, start: {pixel: [10, 2]}, goal: {pixel: [19, 38]}}
  - {id: r7, start: {pixel: [12, 2]}, goal: {pixel: [17, 38]}}
  - {id: r8, start: {pixel: [14, 2]}, goal: {pixel: [15, 38]}}
  - {id: r9, start: {pixel: [15, 2]}, goal: {pixel: [14, 38]}}
  - {id: r10, start: {pixel: [17, 2]}, goal: {pixel: [12, 38]}}
  - {id: r11, start: {pixel: [19, 2]}, goal: {pixel: [10, 38]}}
  - {id: r12, start: {pixel: [20, 2]}, goal: {pixel: [9, 38]}}
  - {id: r13, start: {pixel: [22, 2]}, goal: {pixel: [7, 38]}}
  - {id: r14, start: {pixel: [24, 2]}, goal: {pixel: [5, 38]}}
  - {id: r15, start: {pixel: [25, 2]}, goal: {pixel: [4, 38]}}
  - {id: r16, start: {pixel: [27, 2]}, goal: {pixel: [2, 38]}}
  - {id: r17, start: {pixel: [2, 5]}, goal: {pixel: [27, 35]}}
  - {id: r18, start: {pixel: [7, 5]}, goal: {pixel: [22, 35]}}
  - {id: r19, start: {pixel: [12, 5]}, goal: {pixel: [17, 35]}}
  - {id: r20, start: {pixel: [17, 5]}, goal: {pixel: [12, 35]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
