# The benchmark cast: the paper's data (Tables 1, 2 with the reading notes' corrections),
# 5 m of DT-5-F laid out behind the rod tip, a straight horizontal stroke to 30 m/s at
# 0.5 s (3 m of tip travel), then a stop by 0.7 s with a rounded dip of 0.13 m (the
# rod-tip formulas are in flycast_ros/core/rod_tip.py). Every key not given takes the default of
# flycast_ros/config/scenario.py (DEFAULTS).
name: benchmark
duration: 1.13
line: {preset: DT-5-F, length: 5.0}
fly: {enabled: true, mass: 7.5e-5, drag_coefficient: 1.0, radius: 0.0075}
environment: {air_density: 1.29, g: 9.81, drag: true, gravity: true}
initial: {shape: straight, angle_deg: 180.0}
rod_tip:
  type: stroke
  peak_speed: 30.0
  stroke_time: 0.5
  exponent: 8.0
  stop_time: 0.2
  dip_angle_deg: 10.0
  dip_turn_fraction: 1.0
solver: {method: block, discretisation: box, ds: 0.01, time_scheme: newmark, gamma: 0.6}
schedule: {type: adaptive, dt_coarse: 0.0075, dt_fine: 0.0002}
output: {interval: 0.01}
