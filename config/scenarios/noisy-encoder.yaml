# A coarse, noisy encoder (quantum 0.05 rad/s, noise 0.02 rad/s) under the lesson's reference.
# The shipped dead zone (0.015) is below this noise: see how far the estimates wander.
name: noisy-encoder
duration: 30.0
sample_time: 0.02
seed: 21
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.02
  process_noise_std: 0.002
  encoder_quantum: 0.05
  input_delay_samples: 0
reference:
  - {until: 2.0, constant: 0.0}
  - {until: 8.0, constant: 6.0}
  - {until: 14.0, constant: 10.0}
  - {until: 20.0, constant: 4.0}
  - {offset: 7.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
metrics:
  settle_time: 2.0
