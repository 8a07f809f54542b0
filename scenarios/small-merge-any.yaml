# merge-2 with free timing: the same robots, map and routes, but scan phases "any"
# (each robot's first scan at any ms 0..139) and move jitter 50 ms (a crossing
# takes 460..560 ms instead of 510). With phase 0 and no jitter (merge-2) "col"
# waits at (9,4) for "row" to pass and nobody collides; here some choices let
# "col" decide on a scan that still shows "row" in (6,3), outside its south-west
# lane, and both enter (8,3): a crossing/merge collision (tests: seed 25).

name: small-merge-any
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.1
  speed: 0.5
  tolerance: 0
laser: {rate: 140, phase: any}
timing: {jitter: 50}
robots:
  - {id: row, start: {pixel: [8, 2]}, goal: {pixel: [8, 9]}}
  - {id: col, start: {pixel: [2, 9]}, goal: {pixel: [9, 6]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
