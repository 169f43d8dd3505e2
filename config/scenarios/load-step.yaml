# Constant speed with a load torque that steps up tenfold at 10 s and is released at 20 s.
name: load-step
duration: 30.0
sample_time: 0.02
seed: 3
plant:
  segments:
    - {start: 0.0,  inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
    - {start: 10.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.400}
    - {start: 20.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 3.0, ramp: [0.0, 8.0]}
  - {constant: 8.0}
metrics:
  settle_time: 3.0
