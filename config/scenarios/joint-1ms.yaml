# A small robot joint at 1 ms: a payload picked up at 6 s (inertia and load up) and put
# down at 14 s, under ramps and holds of +-20 rad/s and a multisine; a coarser encoder.
name: joint-1ms
duration: 20.0
sample_time: 0.001
seed: 41
plant:
  segments:
    - {start: 0.0,  inertia: 0.0015, viscous_friction: 0.006, torque_constant: 0.090, load_torque: 0.010}
    - {start: 6.0,  inertia: 0.0025, viscous_friction: 0.006, torque_constant: 0.090, load_torque: 0.040}
    - {start: 14.0, inertia: 0.0015, viscous_friction: 0.006, torque_constant: 0.090, load_torque: 0.010}
  measurement_noise_std: 0.008
  process_noise_std: 0.001
  encoder_quantum: 0.02
  input_delay_samples: 0
reference:
  - {until: 0.5, constant: 0.0}
  - {until: 1.5, ramp: [0.0, 20.0]}
  - {until: 4.0, constant: 20.0}
  - {until: 5.0, ramp: [20.0, -20.0]}
  - {until: 8.0, constant: -20.0}
  - {until: 9.0, ramp: [-20.0, 5.0]}
  - {until: 12.0, constant: 5.0}
  - {offset: 5.0, sines: [{amplitude: 10.0, frequency_hz: 0.5}, {amplitude: 3.0, frequency_hz: 1.7}]}
metrics:
  settle_time: 0.5
