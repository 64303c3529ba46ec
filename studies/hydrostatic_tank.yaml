# Water at rest in a tank: the pressure of the lowest fluid row against rho g H
# (../shared/REFERENCE.md section 6). H = 0.1 m, l0 = 5 mm (H/l0 = 20), 1 s. Classic MPS never
# settles completely; the summary reports the time mean of the floor pressure over the last 0.2 s
# (as a fraction of rho g H), its noise (standard deviation over time) and the largest spurious
# speed in that window. Run: mpsph run studies/hydrostatic_tank.yaml
name: hydrostatic_tank
description: Classic MPS, water at rest, depth H = 0.1 m, l0 = 5 mm, 1 s.
scene:
  name: hydrostatic_tank
  width: 0.1          # m
  height: 0.1         # m, fluid depth H
  dim: 2
  wall_layers: 4
  pressure_wall_layers: 2
fluid:
  density: 1000.0     # kg/m^3
  rheology: {name: newtonian, viscosity: 1.0e-3}   # Pa s
methods:
  classic_mps:
    kernel: mps
    operators: mps
    free_surface: {name: number_density, beta: 0.97}
    pressure: {name: mps_ppe}
    radii: {operators: 2.1, free_surface: 2.1, pressure: 3.1}
resolutions: [0.005]  # m
time:
  end: 1.0            # s
  dt: 5.0e-4          # s
  samples: 0.001      # s: the floor pressure is averaged over every sample of the last 0.2 s
  snapshots: [0.0, 0.5, 1.0]
metrics:
  - {name: floor_pressure, window: 0.2}
