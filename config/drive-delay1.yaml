# drivectl drive config for a drive that latches commands at its next cycle (one sample of delay).
# Units: seconds, rad/s, the drive's torque command unit (N*m unless the drive scales it).
sample_time: 0.02              # s; must equal the drive's feedback period
reference_model: {time_constant: 0.20}   # s; a_m = exp(-Ts/tau_m), b_m = 1 - a_m
estimator:
  kind: normalized_gradient
  gain: 0.55                   # gamma, 0 < gamma < 2
  normalization: 1.0           # delta > 0
  dead_zone: 0.015             # rad/s; no adaptation while |prediction error| <= this
  initial: {a: 0.80, b: 0.35, d: 0.0}
  bounds: {a: [0.0, 0.9995], b: [0.05, 1.50], d: [-1.50, 1.50]}
  # Instead of bounds, physical ranges (SI units) give the box of every ZOH (a, b, d):
  # physical_bounds:
  #   inertia: [0.01, 0.05]          # kg*m^2
  #   viscous_friction: [0.02, 0.2]  # N*m*s/rad
  #   torque_constant: [0.2, 0.8]    # N*m per command unit
  #   load_torque: [-0.3, 0.3]       # N*m
control:
  torque_limit: 5.0            # command saturates at +-torque_limit
  input_delay_samples: 1       # n: u[k] first acts over [t_k+n, t_k+n+1)
  # torque_rate_limit: 250.0   # command units per second (optional)
