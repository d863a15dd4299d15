# Figures 10(a), 11, 12: the benchmark cast without a fly (free end), gravity off.
name: fly_off_no_gravity
duration: 1.13
environment: {gravity: false}
fly: {enabled: false}
solver: {method: block, discretisation: box, ds: 0.01, time_scheme: newmark, gamma: 0.6}
schedule: {type: adaptive}
