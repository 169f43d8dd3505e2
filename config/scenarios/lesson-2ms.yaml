# The lesson's motor and change at 2 ms: one sample's error is below an encoder quantum, the drift is not.
name: lesson-2ms
duration: 20.0
sample_time: 0.002
seed: 80
plant:
  segments:
    - {start: 0.0,  inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
    - {start: 10.0, inertia: 0.032, viscous_friction: 0.100, torque_constant: 0.450, load_torque: 0.100}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 5.0, constant: 6.0}
  - {until: 12.0, constant: 3.0}
  - {offset: 6.0, sines: [{amplitude: 2.0, frequency_hz: 0.40}]}
metrics:
  settle_time: 1.0
