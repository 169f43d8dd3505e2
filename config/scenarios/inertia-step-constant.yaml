# The inertia triples (and friction rises) at constant speed at 12 s; a ramp down, a hold, then a sine reveal it.
name: inertia-step-constant
duration: 30.0
sample_time: 0.02
seed: 81
plant:
  segments:
    - {start: 0.0, inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
    - {start: 12.0, inertia: 0.060, viscous_friction: 0.100, torque_constant: 0.500, load_torque: 0.040}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 3.0, ramp: [0.0, 6.0]}
  - {until: 18.0, constant: 6.0}
  - {until: 19.0, ramp: [6.0, 2.0]}
  - {until: 24.0, constant: 2.0}
  - {offset: 5.0, sines: [{amplitude: 2.0, frequency_hz: 0.5}]}
metrics:
  settle_time: 3.0
