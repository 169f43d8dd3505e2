# Steps large enough to saturate the torque (5) for a while: up to 25 rad/s of at most 30.
name: saturation
duration: 30.0
sample_time: 0.02
seed: 35
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 7.0, constant: 25.0}
  - {until: 13.0, constant: 5.0}
  - {until: 19.0, constant: 22.0}
  - {offset: 12.0, sines: [{amplitude: 6.0, frequency_hz: 0.3}, {amplitude: 2.0, frequency_hz: 1.1}]}
metrics:
  settle_time: 1.0
