# A light, fast motor sampled at 2 ms: steps and reversals through zero at +-15 rad/s.
name: light-fast
duration: 10.0
sample_time: 0.002
seed: 31
plant:
  segments:
    - {start: 0.0, inertia: 0.002, viscous_friction: 0.010, torque_constant: 0.200, load_torque: 0.005}
  measurement_noise_std: 0.004
  process_noise_std: 0.0005
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 0.5, constant: 0.0}
  - {until: 2.5, constant: 15.0}
  - {until: 4.5, constant: -15.0}
  - {until: 6.0, constant: 5.0}
  - {offset: 0.0, sines: [{amplitude: 10.0, frequency_hz: 0.8}, {amplitude: 3.0, frequency_hz: 2.1}]}
metrics:
  settle_time: 0.5
