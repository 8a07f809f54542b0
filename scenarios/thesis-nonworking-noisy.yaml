# Reference case from the 2023 Timed Rebeca study of five ROS2 warehouse robots
# (facts from the reference note thesis-cases.md: "Environment" and its robot table).
# Map thesis50: 50x50 cells, 0.255 m/cell, origin [-10, -10, 0]; starts and goals
# are image pixels (row, col), row 0 at the top, exactly as the study gives them.
# Non-working case: every robot at 1.6 m/s, stop_zone 0.2 m. Published outcome:
# "Collision with another robot!" (r3 involved, model time about 4,998 ms).
# Noisy variant: the same robots under timing uncertainty -- any scan phase
# (1 ms steps) and +-50 ms on every move, as thesis-cases.md "Timing noise" asks.

name: thesis-nonworking-noisy
map: ../maps/thesis50.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.2
  turn_rate: 360
  max_waiting_time: 1500
  scan_first: false
  tolerance: 2
laser: {rate: 140, fov: 180, angle_increment: 2, max_range: 10.0, phase: any, phase_step: 1}
timing: {jitter: 50}
planner: {algorithm: study, inflation: auto, combine_zigzag: true}  # the study's own planner (DESIGN §5)
recovery: {backoff_steps: [1, 2, 3], max_replans: 2}
robots:
  - {id: r1, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}, speed: 1.6}
  - {id: r2, start: {pixel: [25, 5]}, goal: {pixel: [48, 35]}, speed: 1.6}
  - {id: r3, start: {pixel: [5, 25]}, goal: {pixel: [48, 25]}, speed: 1.6}
  - {id: r4, start: {pixel: [5, 35]}, goal: {pixel: [48, 15]}, speed: 1.6}
  - {id: r5, start: {pixel: [5, 45]}, goal: {pixel: [48, 5]}, speed: 1.6}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
