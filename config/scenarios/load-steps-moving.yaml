# Load steps (0.02 -> 0.25 -> -0.10 -> 0.05 N m, every 8 s) under a slow sine: loads change while the speed moves.
name: load-steps-moving
duration: 30.0
sample_time: 0.02
seed: 77
plant:
  segments:
    - {start: 0.0, inertia: 0.030, viscous_friction: 0.060, torque_constant: 0.600, load_torque: 0.020}
    - {start: 8.0, inertia: 0.030, viscous_friction: 0.060, torque_constant: 0.600, load_torque: 0.250}
    - {start: 16.0, inertia: 0.030, viscous_friction: 0.060, torque_constant: 0.600, load_torque: -0.100}
    - {start: 24.0, inertia: 0.030, viscous_friction: 0.060, torque_constant: 0.600, load_torque: 0.050}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {offset: 5.0, sines: [{amplitude: 2.0, frequency_hz: 0.25}]}
metrics:
  settle_time: 2.0
