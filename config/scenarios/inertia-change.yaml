# A coupled load: the inertia goes up 2.5 times at 10 s; the torque constant drops 30 % at 20 s.
name: inertia-change
duration: 30.0
sample_time: 0.02
seed: 36
plant:
  segments:
    - {start: 0.0,  inertia: 0.020, viscous_friction: 0.080, torque_constant: 0.500, load_torque: 0.040}
    - {start: 10.0, inertia: 0.050, viscous_friction: 0.090, torque_constant: 0.500, load_torque: 0.050}
    - {start: 20.0, inertia: 0.050, viscous_friction: 0.090, torque_constant: 0.350, load_torque: 0.050}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {offset: 6.0, sines: [{amplitude: 3.0, frequency_hz: 0.3}, {amplitude: 1.5, frequency_hz: 0.8}]}
metrics:
  settle_time: 1.0
