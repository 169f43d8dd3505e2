# A heavy motor (inertia 0.15 kg m^2, time constant 0.5 s) with a large load: steps and a sine.
name: heavy-slow
duration: 40.0
sample_time: 0.02
seed: 32
plant:
  segments:
    - {start: 0.0, inertia: 0.150, viscous_friction: 0.300, torque_constant: 1.200, load_torque: 0.300}
  measurement_noise_std: 0.004
  process_noise_std: 0.001
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 2.0, constant: 0.0}
  - {until: 10.0, constant: 4.0}
  - {until: 18.0, constant: 9.0}
  - {until: 26.0, constant: 2.0}
  - {offset: 6.0, sines: [{amplitude: 3.0, frequency_hz: 0.15}, {amplitude: 1.0, frequency_hz: 0.55}]}
metrics:
  settle_time: 2.0
