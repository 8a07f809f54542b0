# Merge into one cell on small12 (0.255 m cells, y up): "east" drives east along
# y = 3 from (2,3), "north" drives north along x = 3 from (3,2); both enter cell
# (3,3) from t = 0 at 0.5 m/s (510 ms per cell, no turn). Neither is in the other's
# lane (lanes are one cell wide: 0.22 m < 0.255 m), so both move and collide:
# their centres are sqrt(2)*(1 - t/510) cells apart, below 0.2 m from
# t = 510 - 200*sqrt(2) = 227.157 ms, between the scan at 140 ms and the half-way
# switch at 255 ms. Expected: no_collision violated (crossing/merge, same target cell).

name: small-merge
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
  - {id: east, start: {cell: [2, 3]}, goal: {cell: [5, 3]}}
  - {id: north, start: {cell: [3, 2]}, goal: {cell: [3, 5]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
