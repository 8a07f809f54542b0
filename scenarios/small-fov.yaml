# Field-of-view blindness while turning, on small12. "turner" stands in (6,3) facing
# east (start_heading 0) and must drive west to (2,3); "parked" stands in (4,3), two
# cells behind it, and is already at its goal. The laser sees +-90 deg around the
# heading, so at t = 0 the turner does not see the parked robot, finds its lane
# free and starts the 180 deg turn (500 ms at 360 deg/s); scans at 140, 280, 420 ms
# (still facing east) do not record it, the scan at 560 ms (facing west) does. It
# arrives in (5,3) at 1010 ms, finds the parked robot in its lane and waits.

name: small-fov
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
  - {id: turner, start: {cell: [6, 3]}, goal: {cell: [2, 3]}, start_heading: 0}
  - {id: parked, start: {cell: [4, 3]}, goal: {cell: [4, 3]}}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
