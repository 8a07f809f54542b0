# A safe noisy case on the thesis map whose robots do meet (issue 14): the study's timing
# noise -- any scan phase (1 ms steps) and +-20 ms on every move -- on two robots along
# the top aisle, r2 starting four cells behind r1 at twice its speed. The study planner
# routes r2 one row over past r1's start, so r2 catches up, sees r1 in its lane and
# waits, then overtakes one cell beside it (centres 0.255 m apart, collision distance
# 0.2 m). The z3 engine with symbolic time proves every property for the horizon; that
# the robots really interact shows in `tamodel simulate` (r2 waits) and in the solver's
# no_collision query, which has pairs of moves to rule out (thesis-safe-noisy has none).
name: thesis-follow-noisy
map: ../maps/thesis50.yaml
defaults:
  length: 0.2
  width: 0.2
  safe_margin: 0.02
  stop_zone: 0.4
  turn_rate: 360
  max_waiting_time: 1500
  scan_first: false
  tolerance: 2
laser: {rate: 140, fov: 180, angle_increment: 2, max_range: 10.0, phase: any, phase_step: 1}
timing: {jitter: 20}
planner: {algorithm: study, inflation: auto, combine_zigzag: true}
recovery: {backoff_steps: [1, 2, 3], max_replans: 2}
robots:
  - {id: r1, start: {pixel: [2, 10]}, goal: {pixel: [2, 40]}, speed: 0.7}
  - {id: r2, start: {pixel: [2, 6]}, goal: {pixel: [2, 36]}, speed: 1.4}
check: {properties: [no_collision, in_free_space, all_reach, no_stuck]}
