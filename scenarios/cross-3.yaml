# Three crossing routes in the open lower part of small12: "east" along image row 8,
# "west" along row 7 (beside it, opposite direction), "south" down col 4 crossing
# both (cells pixel (7, 4) and (8, 4)), at three different speeds so the crossings
# fall at nearby times. Exercises crossing collisions, lanes across headings and
# three-robot interleavings.

name: cross-3
map: ../maps/small12.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.2
  tolerance: 0
laser: {rate: 140, phase: 0}
robots:
  - {id: east, start: {pixel: [8, 2]}, goal: {pixel: [8, 9]}, speed: 0.5}
  - {id: south, start: {pixel: [5, 4]}, goal: {pixel: [9, 4]}, speed: 0.6}
  - {id: west, start: {pixel: [7, 7]}, goal: {pixel: [7, 2]}, speed: 0.7}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
