# Plane Poiseuille flow of a Newtonian fluid (as studies/poiseuille.yaml: mu = 1 Pa s, rho = 1000
# kg/m^3, h = 0.01 m, f = 0.2 m/s^2, U = G h^2/(2 mu) = 0.01 m/s) with the SPH-kernel MPS of Xiang &
# Chen 2012 at the paper's radii (3.1 l0 for the operators, 4.1 l0 for the pressure) and mirrored
# wall velocities. As the paper writes it (null_mode_damping 0) the profile alternates row by row:
# eq. (10) then eq. (8) cannot see that mode, so it never decays (RMS error 7.4% of U measured).
# The split form (null_mode_damping 1: the MPS Laplacian for div(mu grad u), eq. 8 for the rest)
# removes it (0.15%). Run: mpsph run studies/poiseuille_sph_stress.yaml
name: poiseuille_sph_stress
description: Newtonian plane Poiseuille flow with the SPH divergence of the stress, the SPH-kernel MPS (Xiang & Chen 2012) with and without the null-mode correction and ISPH (Shao & Lo 2003), at 20 and 40 particles across.
scene:
  name: channel
  half_gap: 0.01        # m
  body_force: 0.2       # m/s^2 along x
  wall_layers: 4
  pressure_wall_layers: 2
fluid:
  density: 1000.0       # kg/m^3
  rheology: {name: newtonian, viscosity: 1.0}   # Pa s
methods:
  xiang_chen:
    kernel: cubic_spline
    operators: xiang_chen
    pressure: {name: mps_ppe}
    radii: {operators: 3.1, free_surface: 2.1, pressure: 4.1}
    wall_velocity: mirror
  xiang_chen_split:
    kernel: cubic_spline
    operators: {name: xiang_chen, null_mode_damping: 1.0}
    pressure: {name: mps_ppe}
    radii: {operators: 3.1, free_surface: 2.1, pressure: 4.1}
    wall_velocity: mirror
  isph_stress:          # ISPH with Shao & Lo's stress form (the plugin's default viscous_form)
    kernel: cubic_spline
    operators: sph
    pressure: {name: isph_ppe}
    radii: {operators: 2.6, free_surface: 2.6, pressure: 2.6}
    wall_velocity: mirror
resolutions: [0.001]    # m: 20 particles across the gap (the slow test adds 0.0005 m, 40 across)
time:
  end: 0.4              # s, 4 h^2/nu
  dt: 2.0e-4            # s (explicit limit of eq. 8 at a free surface 1.5 l0^2/nu = 1.5e-3 s)
  samples: 0.01         # s
  snapshots: [0.4]
metrics:
  - {name: velocity_profile, flow: poiseuille}
