# Figures 10(b), 11, 12: the benchmark cast with the fly, gravity off.
name: fly_on_no_gravity
duration: 1.13
environment: {gravity: false}
fly: {enabled: true}
solver: {method: block, discretisation: box, ds: 0.01, time_scheme: newmark, gamma: 0.6}
schedule: {type: adaptive}
