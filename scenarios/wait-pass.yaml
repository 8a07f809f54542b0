# Waiting for a robot to pass, on small12: "passer" drives east along image row 7;
# "waiter" drives north up col 3 and, one cell in, finds the passer in its lane at
# pixel (7, 3). It must wait (WAITING, re-deciding at each scan) until the passer has
# gone, then continue behind it. Exercises WAITING without recovery, since the wait
# is far below max_waiting_time. The waiter is given in world metres (origin [0, 0],
# 0.255 m cells: cell (3, 2) = pixel (9, 3), cell (3, 9) = pixel (2, 3)).

name: wait-pass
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
  - {id: passer, start: {pixel: [7, 2]}, goal: {pixel: [7, 9]}}
  - {id: waiter, start: {world: [0.8925, 0.6375]}, goal: {world: [0.8925, 2.4225]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
