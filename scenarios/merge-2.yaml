# Merge on small12 (12x12 room, 2x2 pillar): robot "row" drives east along image
# row 8; robot "col" comes down the single lane right of the pillar (col 9) and turns
# south-west into cell pixel (8, 8) while "row" drives into it from the west (both
# about 2.5-3.4 s in). A side/diagonal approach is outside the short east lane, so
# with stop_zone 0.1 m it is the timing that decides whether they collide: with
# phase 0 and no jitter (this file) "col" reaches (9,4) at 2550 ms with "row" in
# its lane, waits, and nobody collides (free phases alone do not change that);
# small-merge-any.yaml adds phase "any" and 50 ms jitter, and some of its runs
# collide in (8,3): this exercises the crossing/merge kind of no_collision.

name: merge-2
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.1
  speed: 0.5
  tolerance: 0
laser: {rate: 140, phase: 0}
robots:
  - {id: row, start: {pixel: [8, 2]}, goal: {pixel: [8, 9]}}
  - {id: col, start: {pixel: [2, 9]}, goal: {pixel: [9, 6]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
