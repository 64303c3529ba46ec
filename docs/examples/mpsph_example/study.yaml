# A small dam break of a Herschel-Bulkley mud with ISPH on the Wendland C2 kernel: both components come
# from this package (mpsph plugins lists them as third-party). Run: mpsph run study.yaml
name: example_herschel_bulkley
description: A 5 cm x 10 cm column of a regularised Herschel-Bulkley fluid, ISPH with the Wendland C2 kernel, 0.1 s.
scene: {name: dam_break, column_width: 0.05, column_height: 0.1, tank_length: 0.3}   # m
fluid:
  density: 1200.0          # kg/m^3
  rheology: {name: herschel_bulkley, yield_stress: 5.0, consistency: 0.5, index: 0.6}   # Pa, Pa s^n, 1
methods:
  isph_wendland:
    kernel: wendland_c2
    operators: {name: sph, viscous_form: split}
    free_surface: {name: density_ratio, threshold: 0.99}
    pressure: {name: isph_ppe}
    radii: {operators: 3.6, free_surface: 3.6, pressure: 3.6}   # Wendland C2 wants a wide support (tests)
    viscous_step: implicit  # mu up to K gamma_min^(n-1) + tau_y m = 32 Pa s: stiff for explicit steps
    wall_velocity: mirror
resolutions: [0.005]        # m
time: {end: 0.1, dt: 5.0e-4, samples: 0.005, snapshots: [0.0, 0.1]}   # s
metrics:
  - {name: front_position}
