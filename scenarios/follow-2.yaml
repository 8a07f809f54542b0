# Following on small12: "follower" starts one cell behind "leader" on image row 8
# and both drive east at the same speed to the end of the row. stop_zone 0 keeps the
# lane to the one cell ahead, so the follower closes up as far as the policy allows:
# this exercises the rear-end kind of no_collision and waiting behind a moving robot.

name: follow-2
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.0
  speed: 0.5
  tolerance: 0
laser: {rate: 140, phase: 0}
robots:
  - {id: leader, start: {pixel: [8, 3]}, goal: {pixel: [8, 9]}}
  - {id: follower, start: {pixel: [8, 2]}, goal: {pixel: [8, 8]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
