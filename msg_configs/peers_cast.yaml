# The peers' common cast (/work/shared/notes/peers.md), the one run in MoorDyn, PyElastica,
# MuJoCo, dismech-python and grunde73/flycastsim: a uniform 5 m line, d = 1 mm,
# rho 1158 kg/m^3, E = 1 GPa (EI = 4.9e-5 N m^2), Cdn = 1 on D ds, Cdt = 0.01 on pi D ds,
# air 1.2 kg/m^3, gravity; a 0.1 g fly with CdA = 2e-5 m^2 (radius sqrt(2e-5/pi) m, Cd 1);
# the line laid out straight behind the rod tip; the tip accelerated along the line
# (+x) at 60 m/s^2 to 30 m/s at 0.5 s, stopped linearly by 0.55 s, then held still
# (peers_tip.csv); 1.2 s simulated. Solver and schedule: the defaults of
# flycast_ros/config/scenario.py. Compared with MoorDyn by benchmarks/moordyn_compare.py.
name: peers_cast
duration: 1.2
line:
  preset: null
  sections: [[5.0, 0.001, 0.001]]
  length: 5.0
  youngs_modulus: 1.0e+9
  density: 1158.0
  drag_normal: 1.0
  drag_tangential: 0.01
fly: {enabled: true, mass: 1.0e-4, drag_coefficient: 1.0, radius: 0.0025231325220201604}
environment: {air_density: 1.2, g: 9.81, drag: true, gravity: true}
initial: {shape: straight, angle_deg: 180.0}
rod_tip: {type: samples, csv: peers_tip.csv}
output: {interval: 0.01}
