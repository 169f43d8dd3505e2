# Almost no friction (a = 0.9998 at 10 ms): the motor is nearly an integrator; ramps and holds.
name: near-integrator
duration: 30.0
sample_time: 0.01
seed: 33
plant:
  segments:
    - {start: 0.0, inertia: 0.030, viscous_friction: 0.0005, torque_constant: 0.400, load_torque: 0.002}
  measurement_noise_std: 0.004
  process_noise_std: 0.0005
  encoder_quantum: 0.01
  input_delay_samples: 0
reference:
  - {until: 1.0, constant: 0.0}
  - {until: 4.0, ramp: [0.0, 12.0]}
  - {until: 10.0, constant: 12.0}
  - {until: 14.0, ramp: [12.0, -6.0]}
  - {until: 20.0, constant: -6.0}
  - {offset: 2.0, sines: [{amplitude: 6.0, frequency_hz: 0.3}, {amplitude: 2.0, frequency_hz: 0.9}]}
metrics:
  settle_time: 1.0
