# The lesson's motor driven back and forth through zero: steps across zero, then a sine.
name: reversals
duration: 30.0
sample_time: 0.02
seed: 34
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 5.0, constant: 8.0}
  - {until: 9.0, constant: -8.0}
  - {until: 13.0, constant: 3.0}
  - {until: 17.0, constant: -3.0}
  - {offset: 0.0, sines: [{amplitude: 8.0, frequency_hz: 0.25}, {amplitude: 2.0, frequency_hz: 0.9}]}
metrics:
  settle_time: 1.0
