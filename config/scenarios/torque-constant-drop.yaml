# At 10 ms: the torque constant drops 30 % at constant speed (only the offset shows), then reversals and a sine.
name: torque-constant-drop
duration: 30.0
sample_time: 0.01
seed: 78
plant:
  segments:
    - {start: 0.0, inertia: 0.015, viscous_friction: 0.050, torque_constant: 0.400, load_torque: 0.030}
    - {start: 10.0, inertia: 0.015, viscous_friction: 0.050, torque_constant: 0.280, load_torque: 0.030}
  measurement_noise_std: 0.003
  process_noise_std: 0.001
  encoder_quantum: 0.005
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 15.0, constant: 8.0}
  - {until: 22.0, constant: -4.0}
  - {offset: 2.0, sines: [{amplitude: 3.0, frequency_hz: 0.5}]}
metrics:
  settle_time: 2.0
